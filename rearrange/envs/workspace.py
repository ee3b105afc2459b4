"""The workspace square on the table and the pixel <-> world maps of its heightmaps.

Conventions (docs/conventions.md): the table top is z = 0; column j <-> world x, row i <-> world y; a pixel's
world point is its cell centre, ``x = x_min + (j + 0.5) * res`` and ``y = y_min + (i + 0.5) * res``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Workspace:
    """A square of side ``size`` metres centred at ``center`` (x, y) on the table, seen as
    ``pixels x pixels`` heightmaps (default 224 x 224 at 2 mm)."""

    center: tuple[float, float] = (0.0, 0.0)
    size: float = 0.448
    pixels: int = 224

    def __post_init__(self):
        if not self.size > 0:
            raise ValueError(f"workspace size={self.size!r} must be > 0 (metres)")
        if not (isinstance(self.pixels, (int, np.integer)) and self.pixels > 0):
            raise ValueError(f"workspace pixels={self.pixels!r} must be a positive integer")

    @property
    def resolution(self) -> float:
        """Metres per pixel."""
        return self.size / self.pixels

    @property
    def x_min(self) -> float:
        return self.center[0] - self.size / 2

    @property
    def y_min(self) -> float:
        return self.center[1] - self.size / 2

    @property
    def bounds(self) -> np.ndarray:
        """[[x_min, x_max], [y_min, y_max]]."""
        return np.array([[self.x_min, self.x_min + self.size], [self.y_min, self.y_min + self.size]])

    def contains(self, x, y, margin: float = 0.0):
        """True where (x, y) lies inside the square shrunk by ``margin`` (negative: grown)."""
        x, y = np.asarray(x), np.asarray(y)
        lo_x, lo_y = self.x_min + margin, self.y_min + margin
        hi_x, hi_y = self.x_min + self.size - margin, self.y_min + self.size - margin
        return (x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)


def pixel_to_world(row, col, workspace: Workspace):
    """Cell centre (x, y) in metres of heightmap pixel (row, col); works element-wise on arrays."""
    res = workspace.resolution
    x = workspace.x_min + (np.asarray(col) + 0.5) * res
    y = workspace.y_min + (np.asarray(row) + 0.5) * res
    return x, y


def world_to_pixel(x, y, workspace: Workspace):
    """(row, col) of the heightmap cell containing world point (x, y). Points outside the workspace
    give indices outside [0, pixels); use ``Workspace.contains`` to check first."""
    res = workspace.resolution
    col = np.floor((np.asarray(x) - workspace.x_min) / res).astype(np.int64)
    row = np.floor((np.asarray(y) - workspace.y_min) / res).astype(np.int64)
    return row, col
