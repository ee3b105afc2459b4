"""The Franka Panda with its parallel-jaw hand (ManiSkill's ``panda`` agent, assets included)."""

from __future__ import annotations

from .base import RobotSpec

PANDA = RobotSpec(
    name="panda",
    agent_uid="panda",
    base_offset=(-0.50, 0.0, 0.0),
    base_yaw=0.0,
    # Arm folded back over its base, TCP at (-0.33, 0, 0.50) relative to the workspace centre:
    # behind the near edge and above the camera frustum there.
    rest_qpos=(0.457, -1.231, -0.173, -2.483, -0.171, 1.266, -0.417, 0.04, 0.04),
    gripper_open=1.0,  # the gripper controller takes normalised targets in [-1, 1]
    gripper_closed=-1.0,
    max_opening=0.08,
    wrist_yaw_range=(-1.6, 1.6),  # joint 7 limits; wider targets fail near the workspace edges
)
