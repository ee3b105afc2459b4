"""What the primitives need to know about a robot, and nothing else.

Every robot's TCP link follows one convention: its z axis points out of the palm (the approach
direction) and its y axis is the gripper's closing axis. A robot module provides one ``RobotSpec``: which ManiSkill agent to load, where its base stands
relative to the workspace, the joint configuration that keeps it out of the camera's view, and the
gripper's numbers. The primitives (``rearrange.envs.primitives``) read only this, so a new robot is
one new module plus one registry entry.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    name: str
    agent_uid: str  # the @register_agent uid ManiSkill loads
    base_offset: tuple[float, float, float]  # base position relative to the workspace centre (m)
    base_yaw: float  # base yaw about world z (rad)
    rest_qpos: tuple[float, ...]  # all active joints (arm + gripper), clear of the camera's view
    gripper_open: float  # gripper action (controller target) for fully open
    gripper_closed: float  # gripper action for closed (slightly past contact so it squeezes)
    max_opening: float  # distance between the fingers when open (m)
    wrist_yaw_range: tuple[float, float]  # closing-axis yaws (rad, world) the wrist can reach top-down
    grasp_depth: float = 0.02  # how far below the surface height at the pixel the TCP goes for GRASP
    min_tcp_height: float = 0.012  # the TCP never goes lower than this above the table (m)
    held_opening_min: float = 0.004  # finger gap above which "something is between the fingers"
    # module whose import registers ``agent_uid`` with ManiSkill; None when ManiSkill ships the agent.
    # Imported only when an env is made, so the registry stays free of ManiSkill imports.
    agent_module: str | None = None

    def register_agent(self):
        """Make sure ManiSkill knows ``agent_uid`` (imports ``agent_module`` once)."""
        if self.agent_module is not None:
            importlib.import_module(self.agent_module)

    def reachable_yaw(self, yaw: float, slack: float = 1e-3) -> bool:
        """Whether the wrist can turn the closing axis to ``yaw`` (mod 2 pi) exactly, unclipped.
        ``slack`` (rad) absorbs the tracking error of a measured yaw at the edge of the range."""
        lo, hi = self.wrist_yaw_range
        candidate = yaw + 2 * np.pi * np.round(((lo + hi) / 2 - yaw) / (2 * np.pi))
        return bool(lo - slack <= candidate <= hi + slack)

    def feasible_yaw(self, yaw: float, symmetric: bool) -> float:
        """A closing-axis yaw equivalent to ``yaw`` (mod pi if ``symmetric``, else mod 2 pi) inside
        the wrist's range, or the nearest edge of the range when there is none."""
        lo, hi = self.wrist_yaw_range
        period = np.pi if symmetric else 2 * np.pi
        centre = (lo + hi) / 2
        candidate = yaw + period * np.round((centre - yaw) / period)
        return float(np.clip(candidate, lo, hi))
