"""The UR5 arm with a two-finger parallel-jaw gripper (the paper's simulated robot).

ManiSkill has no UR5: the arm comes from the PyPI package ``example-robot-data`` and the gripper is
simple geometry of our own (a palm box and two prismatic finger boxes, like VPG's RG2 in spirit);
``ur5_agent`` merges both into one URDF and registers the ManiSkill agent. This module holds every
UR5 number and stays light (no ManiSkill import): the registry imports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import RobotSpec


@dataclass(frozen=True)
class GripperGeometry:
    """The parallel-jaw gripper, in the tool flange frame (z out of the flange, y the closing axis)."""

    palm_half_size: tuple[float, float, float] = (0.022, 0.058, 0.02)  # palm box, flush on the flange
    finger_half_size: tuple[float, float, float] = (0.011, 0.006, 0.025)  # x wide, y thick, z long
    finger_travel: float = 0.04  # each finger's stroke: 8 cm between the pads when open, like the Panda's
    tcp_above_tips: float = 0.009  # TCP this far above the fingertips (as on the Panda's hand)
    palm_mass: float = 0.35
    finger_mass: float = 0.03
    pad_friction: float = 2.0  # finger friction; with the objects' 1.0 PhysX averages to 1.5

    @property
    def finger_base(self) -> float:
        """Flange-to-finger-root distance along the approach axis (the palm's bottom face)."""
        return 2 * self.palm_half_size[2]

    @property
    def tcp_offset(self) -> float:
        """Flange-to-TCP distance along the approach axis."""
        return self.finger_base + 2 * self.finger_half_size[2] - self.tcp_above_tips


GRIPPER = GripperGeometry()

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

UR5 = RobotSpec(
    name="ur5",
    agent_uid="ur5",
    agent_module="rearrange.envs.robots.ur5_agent",
    # 0.40 m behind the workspace centre: the far corners are then 0.66 m from the base axis (the
    # arm ~90% stretched at travel height there) and the near edge 0.18 m (not folded up).
    base_offset=(-0.40, 0.0, 0.0),
    base_yaw=0.0,
    # Elbow up, wrist down, TCP at (-0.25, 0.11, 0.45) relative to the workspace centre: behind the
    # near edge and above the camera frustum there. The TCP stays 0.15 m in front of the base axis
    # so that no straight path from rest into the workspace passes over the shoulder, where the
    # UR's shoulder singularity (TCP 0.11 m from that axis) would fling the wrist around.
    rest_qpos=(0.0, -2.288, 1.74, -1.023, -1.5708, 0.0, GRIPPER.finger_travel, GRIPPER.finger_travel),
    gripper_open=1.0,  # the gripper controller takes normalised targets in [-1, 1]
    gripper_closed=-1.0,
    max_opening=2 * GRIPPER.finger_travel,
    # wrist 3 turns +-2 pi: every closing-axis yaw is reachable top-down
    wrist_yaw_range=(-math.pi, math.pi),
)
