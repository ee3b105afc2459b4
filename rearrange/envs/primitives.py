"""PUSH, GRASP and PLACE executed by the robot in physics, from (rotation, pixel) and the heightmap.

The robot moves its TCP along straight Cartesian segments of waypoints, one per control step (no
motion planner). Each waypoint is the absolute TCP pose that ManiSkill's ``pd_ee_pose`` controller
takes, and it is solved the way that controller solves it on the CPU (SAPIEN's Pinocchio CLIK from
the current joint positions, the controller's own model and joint masks), then driven as joint
targets of the arm's PD drives. Calling the Pinocchio model directly, with numpy, skips the
controller's batch-1 torch pose algebra, which took about half the time of a primitive. Each
primitive starts and ends at the robot's rest pose, out of the camera's view. Nothing is teleported:
objects move only by contact with the gripper.

Only ``RobotSpec`` numbers are robot-specific; the motions here are the same for every robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import sapien
import torch
from transforms3d.quaternions import mat2quat

from .task import TabletopRearrangeEnv

TRAVEL_HEIGHT = 0.20  # TCP height for moving across the workspace (m)
MAX_SPEED = 0.03  # Cartesian waypoint spacing per control step when travelling (m)
SLOW_SPEED = 0.012  # waypoint spacing near objects (m)
MAX_TURN = 0.35  # yaw change per control step (rad)
POSITION_TOLERANCE = 0.004  # a segment ends when the TCP is this close to its target (m)
PUSH_LENGTH = 0.10  # VPG's push length (m)
PUSH_HEIGHT = 0.012  # TCP height above the surface during a push (m)
PUSH_BACKOFF = 0.025  # the push starts this far behind the chosen point (m)
PUSH_SUPPORT_RADIUS = 0.015  # a PUSH keeps above the highest surface within this radius of its start (m)
PLACE_CLEARANCE = 0.008  # gap between the held object's bottom and the surface when released (m)
REST_STEPS = 25  # control steps of the joint-space move to the rest pose
# ... and of the same move with an object in the fingers: at an empty arm's speed, objects held off
# centre slipped out on the way and fell outside the workspace, beside the rest pose, which ends the
# episode (docs/paper-to-code.md); at about half the joint speed (45 interpolation steps against 20)
# the same grasps held.
CARRY_REST_STEPS = 50


def top_down_rotation(yaw: float) -> np.ndarray:
    """World rotation of a TCP pointing straight down with its closing axis (TCP y) at ``yaw``."""
    closing = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    approach = np.array([0.0, 0.0, -1.0])
    return np.stack([np.cross(closing, approach), closing, approach], axis=1)


@dataclass
class MotionResult:
    reached: bool
    error: float  # final TCP position error (m)


class RobotMotion:
    """Cartesian motions of one robot's TCP in a ``TabletopRearrangeEnv``."""

    def __init__(self, task: TabletopRearrangeEnv, on_control_step: Callable[[], None] | None = None):
        self.task = task
        self.spec = task.robot_spec
        self.on_control_step = on_control_step
        self.control_steps = 0
        self.gripper_target = self.spec.gripper_open
        self._agent = None  # the ManiSkill agent that the handles below belong to (``_bind``)

    def _bind(self):
        """Handles on the current robot: its SAPIEN articulation and TCP link (read without torch) and
        ``pd_ee_pose``'s Pinocchio model and joint orders. A reset rebuilds the scene and the agent
        (ManiSkill's reconfiguration), so they are looked up again whenever the agent changed."""
        agent = self.task.agent
        if agent is self._agent:
            return
        controllers = agent.controller.controllers
        self._arm, self._gripper = controllers["arm"], controllers["gripper"]
        kinematics = self._arm.kinematics  # pd_ee_pose's solver: Pinocchio on the CPU
        self._pinocchio = kinematics.pmodel
        self._ik_link = kinematics.end_link_idx
        self._ik_joints = kinematics.pmodel_active_joint_indices.cpu().numpy()  # articulation -> model order
        self._ik_qmask = kinematics.qmask.cpu().numpy().astype(np.int32)
        self._ik_arm = kinematics.pmodel_controlled_joint_indices.cpu().numpy()  # model order -> arm joints
        self._robot = agent.robot._objs[0]
        self._tcp = agent.tcp._objs[0]
        # from the spec, not read back from the simulator: a restored scene reads it back a float
        # rounding apart, and a resumed run must move exactly as an uninterrupted one
        self._base_p, base_yaw = self.task.robot_base()
        c, s = np.cos(-base_yaw), np.sin(-base_yaw)
        self._to_base = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        self._agent = agent

    # ---------------------------------------------------------------- low level
    def tcp_position(self) -> np.ndarray:
        self._bind()
        return np.asarray(self._tcp.entity_pose.p, dtype=np.float64)

    def tcp_yaw(self) -> float:
        """Yaw of the closing axis (TCP y axis) about world z."""
        self._bind()
        q = np.asarray(self._tcp.entity_pose.q, dtype=np.float64)
        # the TCP y axis is R[:, 1]; its yaw is atan2 of its xy components. Written out rather than
        # ManiSkill's rotation_conversions.quaternion_to_matrix, which divides by |q|^2 first: that
        # changes the last bits, and contact grows them to ~1e-6 m in the oracle's trajectories
        w, x, y, z = q
        ry = np.array([2 * (x * y - w * z), 1 - 2 * (x * x + z * z)])
        return float(np.arctan2(ry[1], ry[0]))

    def finger_gap(self) -> float:
        """Distance between the fingers (m), from the gripper joints (the paper's antipodal distance)."""
        qpos = self.task.agent.robot.get_qpos()[0].cpu().numpy()
        return float(np.sum(qpos[-2:]))

    def arm_joint_targets(self, position: np.ndarray, yaw: float) -> np.ndarray:
        """Arm joint positions that put the TCP at ``position`` (world) pointing down with its closing
        axis at ``yaw``: ``pd_ee_pose``'s CPU solve (100 CLIK iterations from the current joint
        positions). Where that does not converge, the current joint positions, as ``pd_ee_pose``
        does (the arm holds where it is instead of keeping an older target)."""
        self._bind()
        target = sapien.Pose(
            self._to_base @ (np.asarray(position, np.float64) - self._base_p),
            mat2quat(self._to_base @ top_down_rotation(yaw)),
        )
        qpos = self._robot.get_qpos()[self._ik_joints]
        result, success, _ = self._pinocchio.compute_inverse_kinematics(
            self._ik_link, target, initial_qpos=qpos, active_qmask=self._ik_qmask, max_iterations=100
        )
        return np.asarray(result if success else qpos)[self._ik_arm]

    def _command(self, position: np.ndarray, yaw: float):
        self._arm.set_drive_targets(torch.as_tensor(self.arm_joint_targets(position, yaw), dtype=torch.float32)[None])
        self.task.control_step(None)
        self.control_steps += 1
        if self.on_control_step is not None:
            self.on_control_step()

    # ---------------------------------------------------------------- motions
    def move_to(self, position, yaw: float, speed: float = MAX_SPEED, settle_steps: int = 25) -> MotionResult:
        """Straight line from the current TCP position to ``position`` (world), turning to ``yaw``."""
        position = np.asarray(position, dtype=np.float64)
        start, start_yaw = self.tcp_position(), self.tcp_yaw()
        turn = (yaw - start_yaw + np.pi) % (2 * np.pi) - np.pi
        # wrist rotation is in the commanded yaw itself; interpolate it with the position
        n = int(max(np.ceil(np.linalg.norm(position - start) / speed), np.ceil(abs(turn) / MAX_TURN), 1))
        for i in range(1, n + 1):
            a = i / n
            self._command(start + a * (position - start), start_yaw + a * turn if abs(turn) > 1e-9 else yaw)
        for _ in range(settle_steps):
            if np.linalg.norm(self.tcp_position() - position) < POSITION_TOLERANCE:
                break
            self._command(position, yaw)
        error = float(np.linalg.norm(self.tcp_position() - position))
        return MotionResult(error < POSITION_TOLERANCE, error)

    def set_gripper(self, target: float, steps: int = 12):
        position, yaw = self.tcp_position(), self.tcp_yaw()
        self.gripper_target = target
        self._bind()
        self._gripper.set_action(torch.tensor([[target]], dtype=torch.float32))
        for _ in range(steps):
            self._command(position, yaw)

    def go_rest(self, steps: int = REST_STEPS):
        """Lift, then interpolate in joint space back to the rest configuration. Joint space (not
        Cartesian) so that the redundant arm's elbow returns to the same place every time instead
        of drifting through its null space over many IK-driven primitives."""
        pos = self.tcp_position()
        if pos[2] < TRAVEL_HEIGHT - 0.01:
            self.move_to([pos[0], pos[1], TRAVEL_HEIGHT], self.tcp_yaw(), settle_steps=5)
        arm = self.task.agent.controller.controllers["arm"]
        n_arm = len(arm.joints)
        start = self.task.agent.robot.get_qpos()[0, :n_arm].clone()
        rest = torch.as_tensor(self.spec.rest_qpos[:n_arm], dtype=start.dtype)
        for i in range(1, steps + 1):
            arm.set_drive_targets((start + (rest - start) * min(1.0, i / (steps - 5)))[None])
            self.task.control_step(None)
            self.control_steps += 1
            if self.on_control_step is not None:
                self.on_control_step()
        arm.reset()  # the controller's own targets restart from where the arm now is


@dataclass
class PrimitiveOutcome:
    reached: bool  # every segment reached its target
    grasped: bool = False  # GRASP: something is between the fingers after the lift
    tcp_grasp_height: float = 0.0  # GRASP: TCP height while closing (m)


class Primitives:
    """The three motion primitives. ``yaw`` arguments are world angles (rad); positions are world
    metres; ``surface_height`` is the heightmap value (m) the caller read at the target pixel."""

    def __init__(self, motion: RobotMotion):
        self.motion = motion
        self.spec = motion.spec
        self.grasp_yaw = 0.0  # closing-axis yaw of the last GRASP; PLACE turns relative to it

    def place_rotation_mask(self, num_rotations: int) -> np.ndarray:
        """[R] bool: PLACE rotation k can turn the held object by exactly k * 2 pi / R, i.e. the
        wrist reaches ``grasp_yaw + k * 2 pi / R`` (mod 2 pi). The Panda's wrist spans about half a
        turn, so about half the rotations are out of reach; the env makes them illegal."""
        return np.array(
            [self.spec.reachable_yaw(self.grasp_yaw + k * 2 * np.pi / num_rotations) for k in range(num_rotations)]
        )

    def place_yaw(self, yaw_change: float) -> float:
        """Closing-axis yaw the wrist turns to for a PLACE with ``yaw_change`` (ValueError when the
        wrist cannot reach it: a PLACE never turns the object by less than its action says)."""
        target = self.grasp_yaw + yaw_change
        if not self.spec.reachable_yaw(target):
            lo, hi = self.spec.wrist_yaw_range
            raise ValueError(
                f"a yaw change of {yaw_change:.3f} rad from the grasp yaw {self.grasp_yaw:.3f} rad is "
                f"beyond the {self.spec.name} wrist's range [{lo}, {hi}] rad"
            )
        return self.spec.feasible_yaw(target, symmetric=False)

    def push(self, x: float, y: float, yaw: float, start_height: float) -> PrimitiveOutcome:
        """Closed gripper lowered just behind (x, y), then a straight 10 cm push along ``yaw``.
        ``start_height`` is the highest surface under the start of the push: the gripper stays
        above it, so it never drives down into an object."""
        m = self.motion
        direction = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        start = np.array([x, y, 0.0]) - PUSH_BACKOFF * direction
        end = start + PUSH_LENGTH * direction
        z = max(start_height, 0.0) + PUSH_HEIGHT
        # fingers side by side across the push direction: closing axis perpendicular to it
        grip_yaw = self.spec.feasible_yaw(yaw + np.pi / 2, symmetric=True)
        m.set_gripper(self.spec.gripper_closed, steps=6)
        ok = m.move_to([start[0], start[1], TRAVEL_HEIGHT], grip_yaw).reached
        ok &= m.move_to([start[0], start[1], z], grip_yaw, speed=SLOW_SPEED).reached
        ok &= m.move_to([end[0], end[1], z], grip_yaw, speed=SLOW_SPEED, settle_steps=10).reached
        m.go_rest()
        m.set_gripper(self.spec.gripper_open, steps=6)
        return PrimitiveOutcome(bool(ok))

    def grasp(self, x: float, y: float, yaw: float, surface_height: float) -> PrimitiveOutcome:
        """Top-down grasp: open, descend to ``surface_height - grasp_depth``, close, lift. The closing
        axis is at ``yaw`` (mod pi: a parallel-jaw grasp is symmetric)."""
        m, spec = self.motion, self.spec
        grip_yaw = spec.feasible_yaw(yaw, symmetric=True)
        z = max(surface_height - spec.grasp_depth, spec.min_tcp_height)
        m.set_gripper(spec.gripper_open, steps=1)
        r1 = m.move_to([x, y, TRAVEL_HEIGHT], grip_yaw)
        r2 = m.move_to([x, y, z], grip_yaw, speed=SLOW_SPEED)
        ok = r1.reached and r2.reached
        self.grasp_yaw = m.tcp_yaw()
        m.set_gripper(spec.gripper_closed, steps=15)
        m.move_to([x, y, TRAVEL_HEIGHT], grip_yaw, speed=SLOW_SPEED, settle_steps=5)
        grasped = m.finger_gap() > spec.held_opening_min
        m.go_rest(CARRY_REST_STEPS if grasped else REST_STEPS)
        grasped &= m.finger_gap() > spec.held_opening_min
        return PrimitiveOutcome(bool(ok), grasped=bool(grasped), tcp_grasp_height=z)

    def place(self, x: float, y: float, yaw_change: float, surface_height: float, hang: float) -> PrimitiveOutcome:
        """Carry the held object above (x, y), turn it by ``yaw_change`` relative to its orientation
        when it was grasped (the wrist goes to ``place_yaw(yaw_change)``), lower it until it would
        touch ``surface_height`` (the highest surface under it) or meets resistance, open, retreat.
        ``hang`` is how far the object reaches below the TCP (its TCP height at grasp time)."""
        m, spec = self.motion, self.spec
        yaw = self.place_yaw(yaw_change)
        z = max(surface_height, 0.0) + hang + PLACE_CLEARANCE
        ok = m.move_to([x, y, TRAVEL_HEIGHT], yaw).reached
        ok &= m.move_to([x, y, z], yaw, speed=SLOW_SPEED, settle_steps=10).reached
        m.set_gripper(spec.gripper_open, steps=10)
        m.go_rest()
        return PrimitiveOutcome(bool(ok))
