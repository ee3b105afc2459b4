"""Robot registry: ``get_robot("panda")`` returns the ``RobotSpec`` the primitives use."""

from __future__ import annotations

from .base import RobotSpec
from .panda import PANDA

ROBOTS: dict[str, RobotSpec] = {PANDA.name: PANDA}


def get_robot(name: str) -> RobotSpec:
    if name not in ROBOTS:
        raise ValueError(f"robot={name!r} is not supported; allowed: {', '.join(sorted(ROBOTS))}")
    return ROBOTS[name]


__all__ = ["RobotSpec", "ROBOTS", "get_robot"]
