"""The ManiSkill3 task ``TabletopRearrange-v1``: a table, a robot, objects, one overhead RGB-D camera.

The task knows the physical scene only: which objects exist, where they are, where they belong, and
what the camera sees. Scenario generation (``scenarios.py``), the primitives (``primitives.py``) and
the TensorDict interface (``torchrl_env.py``) sit on top of it.

An episode is set by ``reset(options={"scenario": Scenario})``; the objects are rebuilt (their shapes
change every episode, so the task reconfigures on every reset). ``_initialize_episode`` first lays
out the *goal* arrangement with the robot at rest, lets it settle and renders the goal observation;
then it lays out the initial arrangement. The settled goal positions are the goals.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.geometry import rotation_conversions
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import SimConfig

from .heightmaps import rgbd_to_heightmaps
from .objects import build_object
from .rewards import goal_distances, is_completed
from .robots import ROBOTS, get_robot
from .shaders import camera_shader_config, set_picture_formats
from .workspace import Workspace

FULL_COLLECT_EVERY = 8  # scene rebuilds (resets) between full garbage collections (``_clear``)

TABLE_HALF_SIZE = (0.45, 0.45, 0.02)  # the table top is larger than the workspace, centred on it
CAMERA_HEIGHT = 1.0  # metres above the table; high and narrow keeps the view close to orthographic


def yaw_quaternion(yaw) -> np.ndarray:
    """[..., 4] wxyz quaternions of rotations by ``yaw`` about world z (ManiSkill's rotation_conversions)."""
    yaw = torch.as_tensor(np.asarray(yaw, dtype=np.float64))
    axis_angle = torch.stack([torch.zeros_like(yaw), torch.zeros_like(yaw), yaw], dim=-1)
    return rotation_conversions.axis_angle_to_quaternion(axis_angle).numpy()


def euler_quaternion(euler) -> np.ndarray:
    """[..., 4] wxyz quaternions of extrinsic x-y-z Euler angles [..., 3] (roll, pitch, yaw):
    R = Rz(yaw) Ry(pitch) Rx(roll) (ManiSkill's rotation_conversions)."""
    angles = torch.as_tensor(np.asarray(euler, dtype=np.float64))
    matrix = rotation_conversions.euler_angles_to_matrix(angles.flip(-1), "ZYX")
    return rotation_conversions.matrix_to_quaternion(matrix).numpy()


def quaternion_yaw(q) -> np.ndarray:
    """Yaw about world z of wxyz quaternions [..., 4]: the first angle of their intrinsic z-y-x Euler
    angles (ManiSkill's rotation_conversions)."""
    matrix = rotation_conversions.quaternion_to_matrix(torch.as_tensor(np.asarray(q, dtype=np.float64)))
    return rotation_conversions.matrix_to_euler_angles(matrix, "ZYX")[..., 0].numpy()


@dataclass
class RGBD:
    rgb: np.ndarray  # [h, w, 3] uint8
    depth: np.ndarray  # [h, w] metres along the optical axis, 0 where nothing was hit
    intrinsic: np.ndarray  # [3, 3]
    cam2world: np.ndarray  # [4, 4], OpenCV camera convention


@register_env("TabletopRearrange-v1", max_episode_steps=None)
class TabletopRearrangeEnv(BaseEnv):
    """Tabletop rearrangement scene; see the module docstring. CPU simulation, one env."""

    SUPPORTED_ROBOTS = [spec.agent_uid for spec in ROBOTS.values()]  # every registered robot
    SUPPORTED_OBS_MODES = ("none",)  # observations are rendered on demand by ``capture_rgbd``

    def __init__(
        self,
        *args,
        robot: str = "panda",
        workspace: Workspace | None = None,
        camera_pixels: int = 320,
        settle_steps: int = 10,
        completion_threshold: float = 0.05,
        **kwargs,
    ):
        self.robot_spec = get_robot(robot)
        self.robot_spec.register_agent()  # robots ManiSkill does not ship register on import
        self.workspace = workspace or Workspace()
        self.camera_pixels = camera_pixels
        self.settle_steps = settle_steps
        self._rebuilds = 0  # scene rebuilds so far (``_clear``)
        self.completion_threshold = completion_threshold
        self.scenario = None  # set by reset(options={"scenario": ...})
        self.objects = []
        self.goal_positions = np.zeros((0, 3))
        self.goal_yaws = np.zeros(0)
        self.goal_quaternions = np.zeros((0, 4))
        self.goal_rgbd: RGBD | None = None
        kwargs.setdefault("obs_mode", "none")
        kwargs.setdefault("control_mode", "pd_ee_pose")
        kwargs.setdefault("sim_backend", "cpu")
        kwargs.setdefault("render_backend", "cpu")
        kwargs.setdefault("reconfiguration_freq", 1)
        kwargs.setdefault("reward_mode", "none")
        super().__init__(*args, robot_uids=self.robot_spec.agent_uid, **kwargs)

    # ------------------------------------------------------------------ ManiSkill configuration
    def _clear(self):
        """ManiSkill's ``BaseEnv._clear``, with its full ``gc.collect()`` only every
        ``FULL_COLLECT_EVERY`` scene rebuilds on the CPU backend.

        Every episode here has new objects, so every reset rebuilds the scene (``reconfiguration_freq``
        1), and the full collection after each took most of a reset's time. The old scene's
        reference cycles outlive an episode, so only a full collection frees them (without one,
        memory grew by about 0.5 MB per reset); one every few rebuilds bounds that."""
        if self._sim_device.is_cuda():
            return super()._clear()
        self._close_viewer()
        self.agent = None
        self._sensors = dict()
        self._human_render_cameras = dict()
        self.scene = None
        self._hidden_objects = []
        self._rebuilds += 1
        if self._rebuilds % FULL_COLLECT_EVERY == 0:
            gc.collect()

    @property
    def _default_sim_config(self):
        return SimConfig(sim_freq=100, control_freq=20)

    @property
    def _default_sensor_configs(self):
        cx, cy = self.workspace.center
        pose = sapien_utils.look_at(eye=[cx, cy, CAMERA_HEIGHT], target=[cx, cy, 0.0], up=[1, 0, 0])
        # Field of view: the workspace plus a 3 cm margin, so edge objects' tops are in view.
        half = self.workspace.size / 2 + 0.03
        fov = 2 * np.arctan(half / CAMERA_HEIGHT)
        n = self.camera_pixels
        return [CameraConfig("overhead", pose, n, n, fov, 0.05, 3.0, shader_config=camera_shader_config())]

    @property
    def _default_human_render_camera_configs(self):
        cx, cy = self.workspace.center
        pose = sapien_utils.look_at(eye=[cx + 0.55, cy + 0.6, 0.62], target=[cx - 0.2, cy, 0.16])
        return CameraConfig("render_camera", pose, 384, 384, 1.1, 0.01, 10, shader_config=camera_shader_config())

    def _setup_sensors(self, options: dict):
        set_picture_formats()  # the lean pack reads its images as ``minimal`` does (``shaders.py``)
        super()._setup_sensors(options)

    def robot_base(self) -> tuple[np.ndarray, float]:
        """Where the robot's fixed base stands: position (world, m) and yaw (rad), from its spec."""
        spec = self.robot_spec
        cx, cy = self.workspace.center
        return np.array([cx + spec.base_offset[0], cy + spec.base_offset[1], spec.base_offset[2]]), float(spec.base_yaw)

    def _load_agent(self, options: dict):
        position, yaw = self.robot_base()
        super()._load_agent(options, sapien.Pose(p=position.tolist(), q=yaw_quaternion(yaw).tolist()))

    def _load_scene(self, options: dict):
        cx, cy = self.workspace.center
        builder = self.scene.create_actor_builder()
        top = sapien.Pose(p=[cx, cy, -TABLE_HALF_SIZE[2]])
        builder.add_box_collision(top, TABLE_HALF_SIZE)
        builder.add_box_visual(
            top,
            TABLE_HALF_SIZE,
            material=sapien.render.RenderMaterial(base_color=[0.55, 0.55, 0.55, 1.0], roughness=0.9),
        )
        builder.initial_pose = sapien.Pose()
        self.table = builder.build_static(name="table")
        ground = self.scene.create_actor_builder()
        floor = sapien.Pose(p=[0, 0, -0.75], q=[0.7071068, 0, -0.7071068, 0])
        ground.add_plane_collision(floor)
        ground.add_plane_visual(
            floor, scale=(10, 10, 10), material=sapien.render.RenderMaterial(base_color=[0.25, 0.27, 0.3, 1.0])
        )
        ground.initial_pose = sapien.Pose()
        self.ground = ground.build_static(name="ground")

        self.scenario = options.get("scenario", self.scenario)
        specs = self.scenario.objects if self.scenario is not None else []
        self.objects = []
        for i, spec in enumerate(specs):
            # park them far apart below the table until the episode places them
            park = sapien.Pose(p=[cx + 2.0 + 0.2 * i, cy, -0.5])
            self.objects.append(build_object(self.scene, spec, f"object_{i}", park))

    def _load_lighting(self, options: dict):
        self.scene.set_ambient_light([0.45, 0.45, 0.45])
        self.scene.add_directional_light([0.3, 0.2, -1.0], [0.8, 0.8, 0.8], shadow=False)

    # ------------------------------------------------------------------ episodes
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        self.rest_robot()
        if self.scenario is None:
            return
        self.set_object_poses(self.scenario.goal_poses)
        self.settle()
        self.goal_positions = self.object_positions()
        self.goal_yaws = self.object_yaws()
        self.goal_quaternions = self.object_quaternions()
        self.goal_rgbd = self.capture_rgbd()
        self.set_object_poses(self.scenario.initial_poses)
        self.settle()

    def evaluate(self, holding: bool = False) -> dict:
        """ManiSkill's success/fail info, the one place that decides both (``RearrangeEnv.step`` reads
        it): ``success`` when every object is within ``completion_threshold`` of its goal (Sec. IV-B;
        a scene without objects counts as done) and the gripper holds none (``holding``: whether the
        env's last GRASP holds an object, which the task cannot tell from the scene alone); ``fail``
        when one left the workspace; and the privileged ``goal_distances`` [N] (m) they come from."""
        distances = goal_distances(self.object_positions(), self.goal_positions)
        return dict(
            success=torch.tensor([is_completed(distances, self.completion_threshold) and not holding]),
            fail=torch.tensor([bool(self.objects_out_of_workspace().any())]),
            goal_distances=torch.as_tensor(distances),
        )

    # ------------------------------------------------------------------ state access
    def rest_robot(self):
        """Put the robot at its rest configuration (out of the camera's view), at rest, with the
        controller's targets there too."""
        qpos = torch.as_tensor(np.asarray(self.robot_spec.rest_qpos, np.float32))[None]
        self.agent.robot.set_qpos(qpos)
        self.agent.robot.set_qvel(torch.zeros_like(qpos))
        self.hold_robot_still()

    def sleeping_objects(self) -> list[bool]:
        """Which objects PhysX has put to sleep (at rest, skipped by the solver until touched)."""
        return [bool(actor._bodies[0].is_sleeping) for actor in self.objects]

    def set_sleeping_objects(self, sleeping: list[bool]):
        """Put the objects to sleep or wake them as ``sleeping_objects()`` said: setting a pose wakes a
        body, and a sleeping body answers a light touch differently, so a restored state keeps them."""
        for actor, asleep in zip(self.objects, sleeping):
            body = actor._bodies[0]
            body.put_to_sleep() if asleep else body.wake_up()

    def hold_robot_still(self):
        """Reset the controllers to the current joint positions and drive there. (PhysX keeps its
        old drive targets until told otherwise.)"""
        self.agent.controller.reset()
        for controller in self.agent.controller.controllers.values():
            controller.set_drive_targets(controller._target_qpos)

    def control_step(self, action: np.ndarray | None):
        """One control step: a ``pd_ee_pose`` action (arm target + gripper target) or None, which keeps
        the drive targets that were set (the primitives set them themselves, ``RobotMotion``);
        physics only, no rendering."""
        self._step_action(None if action is None else torch.as_tensor(action, dtype=torch.float32)[None])

    def set_object_poses(self, poses: np.ndarray):
        """poses: [N, 6] rows (x, y, z, roll, pitch, yaw) as ``Scenario``'s; objects at rest."""
        poses = np.asarray(poses, np.float64)
        quaternions = euler_quaternion(poses[:, 3:6])
        for actor, row, q in zip(self.objects, poses, quaternions):
            actor.set_pose(
                Pose.create_from_pq(
                    torch.tensor(row[None, :3], dtype=torch.float32), torch.tensor(q[None], dtype=torch.float32)
                )
            )
            actor.set_linear_velocity(torch.zeros(1, 3))
            actor.set_angular_velocity(torch.zeros(1, 3))

    def settle(self, steps: int | None = None):
        """Advance physics with the robot holding still, so objects come to rest."""
        for _ in range((self.settle_steps if steps is None else steps) * self._sim_steps_per_control):
            self.scene.step()

    def object_positions(self) -> np.ndarray:
        """[N, 3] object origins (bottom-centre of the footprint box) in world metres."""
        if not self.objects:
            return np.zeros((0, 3))
        return np.stack([a.pose.p[0].cpu().numpy() for a in self.objects]).astype(np.float64)

    def objects_out_of_workspace(self) -> np.ndarray:
        """[N] bool: the object fell off the table or left the camera's view of the workspace
        (1 cm of slack). An object 10 cm or more above the table is in the gripper and counts as
        inside wherever the arm carries it."""
        p = self.object_positions()
        if len(p) == 0:
            return np.zeros(0, bool)
        outside = ~self.workspace.contains(p[:, 0], p[:, 1], margin=-0.01) & (p[:, 2] < 0.10)
        return outside | (p[:, 2] < -0.02)

    def object_quaternions(self) -> np.ndarray:
        """[N, 4] object orientations (wxyz) in the world."""
        if not self.objects:
            return np.zeros((0, 4))
        return np.stack([a.pose.q[0].cpu().numpy() for a in self.objects]).astype(np.float64)

    def object_yaws(self) -> np.ndarray:
        if not self.objects:
            return np.zeros(0)
        return quaternion_yaw(self.object_quaternions())

    def object_tilts(self) -> np.ndarray:
        """[N] angle (rad) between each object's up axis and world up."""
        if not self.objects:
            return np.zeros(0)
        w, x, y, z = self.object_quaternions().T
        up_z = 1 - 2 * (x * x + y * y)
        return np.arccos(np.clip(up_z, -1, 1))

    def capture_rgbd(self) -> RGBD:
        """Render the overhead camera: RGB, metric depth, intrinsics, camera-to-world (OpenCV)."""
        self.scene.update_render()
        camera = self._sensors["overhead"]
        camera.capture()
        images = camera.get_obs(rgb=True, depth=True, position=False, segmentation=False)
        rgb = images["rgb"][0].cpu().numpy().astype(np.uint8)
        # ManiSkill's minimal shader gives depth as int16 millimetres (like a real RGB-D sensor).
        depth = images["depth"][0, ..., 0].cpu().numpy().astype(np.float32) / 1000.0
        params = camera.get_params()
        extrinsic = params["extrinsic_cv"][0].cpu().numpy()
        cam2world = np.linalg.inv(np.vstack([extrinsic, [0, 0, 0, 1]]))
        return RGBD(rgb, depth.astype(np.float32), params["intrinsic_cv"][0].cpu().numpy(), cam2world)

    def heightmaps(self, rgbd: RGBD | None = None):
        """(color [3,P,P], depth [1,P,P]) heightmaps of the current scene (or of ``rgbd``)."""
        rgbd = rgbd or self.capture_rgbd()
        return rgbd_to_heightmaps(rgbd.rgb, rgbd.depth, rgbd.intrinsic, rgbd.cam2world, self.workspace)
