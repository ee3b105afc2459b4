"""RGB-D image -> orthographic colour and height maps of the workspace (as in VPG).

Every camera pixel is back-projected with the intrinsics to a point in the camera frame, moved to
the world with the camera-to-world transform, and dropped into the workspace cell it falls in.
Each cell keeps its highest point (a z-buffer seen from above); the height is metres above the
table (z = 0). Cells that no point falls in stay 0 height and black.
"""

from __future__ import annotations

import numpy as np

from .workspace import Workspace, world_to_pixel


def depth_to_world_points(depth: np.ndarray, intrinsic: np.ndarray, cam2world: np.ndarray) -> np.ndarray:
    """Back-project a metric depth image.

    Args:
        depth: [h, w] metres along the optical axis (0 where nothing was hit).
        intrinsic: [3, 3] OpenCV intrinsics (fx, fy, cx, cy).
        cam2world: [4, 4] OpenCV-convention camera-to-world transform (x right, y down, z forward).
    Returns:
        [h, w, 3] world points.
    """
    h, w = depth.shape
    fx, fy, cx, cy = intrinsic[0, 0], intrinsic[1, 1], intrinsic[0, 2], intrinsic[1, 2]
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    cam = np.stack([(u - cx) * depth / fx, (v - cy) * depth / fy, depth], axis=-1)
    return cam @ cam2world[:3, :3].T + cam2world[:3, 3]


def points_to_heightmaps(points: np.ndarray, colors: np.ndarray, workspace: Workspace):
    """Z-buffer world points into the workspace grid.

    Args:
        points: [..., 3] world points; colors: [..., 3] matching colours in [0, 1].
    Returns:
        color_heightmap [3, P, P] float32 in [0, 1], depth_heightmap [1, P, P] float32 metres
        (height above the table, clipped at 0), with P = workspace.pixels.
    """
    pts = points.reshape(-1, 3)
    cols = colors.reshape(-1, 3)
    row, col = world_to_pixel(pts[:, 0], pts[:, 1], workspace)
    p = workspace.pixels
    keep = (row >= 0) & (row < p) & (col >= 0) & (col < p) & np.isfinite(pts[:, 2])
    row, col, z, cols = row[keep], col[keep], pts[keep, 2], cols[keep]
    # Sort by cell, then by height: the last entry of each cell is its highest point.
    cell = row * p + col
    order = np.lexsort((z, cell))
    cell, z, cols = cell[order], z[order], cols[order]
    last = np.r_[cell[1:] != cell[:-1], True]
    height = np.zeros(p * p, np.float32)
    color = np.zeros((p * p, 3), np.float32)
    height[cell[last]] = np.maximum(z[last], 0.0)
    color[cell[last]] = cols[last]
    return color.reshape(p, p, 3).transpose(2, 0, 1).copy(), height.reshape(1, p, p)


def rgbd_to_heightmaps(
    rgb: np.ndarray, depth: np.ndarray, intrinsic: np.ndarray, cam2world: np.ndarray, workspace: Workspace
):
    """RGB [h, w, 3] (uint8 or float in [0, 1]) and depth [h, w] metres -> (color [3,P,P], height [1,P,P])."""
    if rgb.dtype == np.uint8:
        rgb = rgb.astype(np.float32) / 255.0
    valid = depth > 0
    points = depth_to_world_points(depth, intrinsic, cam2world)
    points[~valid] = np.nan
    return points_to_heightmaps(points, rgb, workspace)
