"""Robot registry: ``get_robot("panda")`` or ``get_robot("ur5")`` returns the ``RobotSpec`` the primitives use."""

from __future__ import annotations

from .base import RobotSpec
from .panda import PANDA
from .ur5 import UR5

ROBOTS: dict[str, RobotSpec] = {robot.name: robot for robot in (PANDA, UR5)}


def get_robot(name: str) -> RobotSpec:
    if name not in ROBOTS:
        raise ValueError(f"robot={name!r} is not supported; allowed: {', '.join(sorted(ROBOTS))}")
    return ROBOTS[name]


__all__ = ["RobotSpec", "ROBOTS", "get_robot"]
