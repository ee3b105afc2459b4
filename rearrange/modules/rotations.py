"""Image-plane rotations and the frames in which the R orientations are evaluated.

Conventions (docs/conventions.md): column j <-> world x, row i <-> world y, and a direction at angle theta is
the vector (cos theta, sin theta) in (x, y) = (col, row). ``rotate(x, a)`` turns the *content* of a
map by +a about the map's centre in those coordinates: what was at centred position p is afterwards
at R(a) p. Multiples of 90 degrees on square maps use ``torch.rot90`` (exact); other angles use
bilinear ``grid_sample`` with zero padding.

``RotationFrames`` says how R orientations are realised, for both modes of the Q network:

* F *frames*: the input maps are rotated by -phi_f (phi_f = 2*pi*f/F) and the trunks run on each;
* within a frame, R/F *steps*: the feature maps (PUSH, GRASP) or template crops (PLACE) are rotated
  by -theta_s (theta_s = 2*pi*s/R) instead of the input;
* rotation index k = f * (R/F) + s, angle theta_k = phi_f + theta_s.

Faithful mode (VPG) is F = R on a zero-padded canvas big enough for any angle; fast mode is F in
{1, 2, 4}: exact quarter turns of the unpadded maps, so the trunks run F times per observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import torch
import torch.nn.functional as F

TRUNK_STRIDE = 32
"""The largest feature stride (``QNetConfig.feature_stride`` is 8, 16 or 32): faithful-mode canvases are
multiples of it, hence of every stride."""


def rotation_angles(num_rotations: int) -> list[float]:
    """theta_k = k * 2*pi / R for k in [0, R), in radians."""
    return [k * 2.0 * math.pi / num_rotations for k in range(num_rotations)]


def quarter_turns(angle: float) -> int | None:
    """The number of quarter turns (0..3) if ``angle`` is a multiple of 90 degrees, else None."""
    q = angle / (math.pi / 2)
    if abs(q - round(q)) < 1e-9:
        return int(round(q)) % 4
    return None


def rotate(x: torch.Tensor, angle: float, mode: str = "bilinear") -> torch.Tensor:
    """Rotate the content of ``x`` [..., H, W] by +``angle`` radians about its centre (see module doc)."""
    height, width = x.shape[-2:]
    turns = quarter_turns(angle)
    if turns is not None and (height == width or turns % 2 == 0):
        # content rotated by +90 deg in (col, row) coordinates is rot90 with k = -1 (tested)
        return torch.rot90(x, -turns, dims=(-2, -1)) if turns else x
    lead = x.shape[:-2]
    flat = x.reshape(1, -1, height, width)
    cos, sin = math.cos(angle), math.sin(angle)
    # output pixel p samples the input at R(-angle) p, written in normalised grid units
    theta = torch.tensor(
        [[cos, sin * height / width, 0.0], [-sin * width / height, cos, 0.0]],
        dtype=x.dtype if x.is_floating_point() else torch.float32,
        device=x.device,
    ).unsqueeze(0)
    grid = F.affine_grid(theta, [1, 1, height, width], align_corners=False)
    out = F.grid_sample(flat, grid, mode=mode, padding_mode="zeros", align_corners=False)
    return out.reshape(*lead, height, width)


def rotate_points(rows: torch.Tensor, cols: torch.Tensor, angle: float, height: int, width: int):
    """Where the content at (rows, cols) of an H x W map is after ``rotate(map, angle)`` (float)."""
    cy, cx = (height - 1) / 2.0, (width - 1) / 2.0
    x, y = cols.to(torch.float32) - cx, rows.to(torch.float32) - cy
    cos, sin = math.cos(angle), math.sin(angle)
    return sin * x + cos * y + cy, cos * x - sin * y + cx


def canvas_side(height: int, width: int, multiple: int = 1) -> int:
    """Side of the smallest square canvas that holds an H x W map at any rotation, centred.

    It is a multiple of ``multiple`` when the parities allow and always has (side - H) and
    (side - W) even, so that padding is symmetric and keeps the centre where it was.
    """
    if (height - width) % 2:
        raise ValueError(f"height={height} and width={width} must have the same parity to share a centre")
    side = math.ceil(math.hypot(height, width) / multiple) * multiple
    if (side - height) % 2:
        side += 1
    return side


def pad_center(x: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Zero-pad [..., h, w] symmetrically to [..., height, width]."""
    dh, dw = height - x.shape[-2], width - x.shape[-1]
    if dh < 0 or dw < 0 or dh % 2 or dw % 2:
        raise ValueError(f"cannot pad {tuple(x.shape[-2:])} symmetrically to {(height, width)}")
    if dh == 0 and dw == 0:
        return x
    return F.pad(x, (dw // 2, dw // 2, dh // 2, dh // 2))


def crop_center(x: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """The centred [..., height, width] window of [..., h, w]."""
    top, left = (x.shape[-2] - height) // 2, (x.shape[-1] - width) // 2
    return x[..., top : top + height, left : left + width]


def sample_patches(
    x: torch.Tensor, rows: torch.Tensor, cols: torch.Tensor, size: int, angles: Sequence[float]
) -> torch.Tensor:
    """Crops of ``x`` [N, C, H, W] centred at the (float) cells (rows, cols) [N], turned by each angle.

    ``patch[n, a](o) = x[n](centre_n + R(-angle_a) o)`` for offsets o in a ``size`` x ``size`` grid
    of unit cells: the crop's content is rotated by +angle_a, as ``rotate`` would. Bilinear, zeros
    outside. Returns [N, len(angles), C, size, size].
    """
    n, channels, height, width = x.shape
    half = (size - 1) / 2.0
    offsets = torch.arange(size, dtype=torch.float32, device=x.device) - half
    oy, ox = torch.meshgrid(offsets, offsets, indexing="ij")  # [s, s]
    cos = torch.tensor([math.cos(a) for a in angles], device=x.device).view(-1, 1, 1)
    sin = torch.tensor([math.sin(a) for a in angles], device=x.device).view(-1, 1, 1)
    dx, dy = cos * ox + sin * oy, -sin * ox + cos * oy  # R(-angle) o, [A, s, s]
    col = cols.to(torch.float32).view(n, 1, 1, 1) + dx.unsqueeze(0)
    row = rows.to(torch.float32).view(n, 1, 1, 1) + dy.unsqueeze(0)
    grid = torch.stack([(2 * col + 1) / width - 1, (2 * row + 1) / height - 1], dim=-1)  # [N, A, s, s, 2]
    grid = grid.reshape(n, len(angles) * size, size, 2).to(x.dtype)
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.reshape(n, channels, len(angles), size, size).transpose(1, 2)


def evaluate_rotated(
    fn: Callable[..., torch.Tensor],
    inputs: Sequence[torch.Tensor],
    angles: Sequence[float],
    output_size: tuple[int, int],
    padded: bool | None = None,
) -> torch.Tensor:
    """Evaluate a dense head on feature maps rotated by -angle and bring its output back, per angle.

    For each angle a: ``rotate(upsample(fn(*[rotate(t, -a) for t in inputs])), +a)``, computed on a
    zero-padded feature canvas so that nothing is cut off, then cropped to ``output_size`` (the
    bilinear upsampling of the H x W feature grid to ``output_size``). ``fn`` maps [M, C, h, w]
    tensors to [M, 1, h', w']. Returns [M, len(angles), *output_size].

    ``padded``: whether to use the padded canvas. None (default) decides from ``angles``: no canvas
    when every angle is 0, the canvas otherwise. A caller that evaluates a subset of a set of angles
    (the executed rotation only) passes the decision the whole set would have taken, so that the
    values are the same as in the full evaluation (the canvas changes the border of the maps).
    """
    h, w = inputs[0].shape[-2:]
    out_h, out_w = output_size
    if padded is None:
        padded = not all(quarter_turns(a) == 0 for a in angles)
    if not padded:
        if not all(quarter_turns(a) == 0 for a in angles):
            raise ValueError("padded=False is only possible when every angle is 0")
        y = F.interpolate(fn(*inputs), size=output_size, mode="bilinear", align_corners=False)
        return y.repeat(1, len(angles), 1, 1)
    # every angle, 0 included, goes through the same padded canvas, so that all rotations see the
    # same border (bilinear upsampling near the edge mixes in the padding)
    side = canvas_side(h, w)
    up = (side * out_h // h, side * out_w // w)
    outputs = []
    for angle in angles:
        canvas = [rotate(pad_center(t, side, side), -angle) for t in inputs]
        y = F.interpolate(fn(*canvas), size=up, mode="bilinear", align_corners=False)
        outputs.append(crop_center(rotate(y, angle), out_h, out_w))
    return torch.cat(outputs, dim=1)


def sub_rotation_offsets(num_rotations: int, sub_rotations: int) -> tuple[float, ...]:
    """The n = ``sub_rotations`` angle offsets (radians) spread evenly across one of R steps, centred
    on 0: (i - (n - 1) / 2) * 2 pi / (R n) for i < n; (0.0,) for n = 1. Odd n keeps 0 among them."""
    step = 2.0 * math.pi / (num_rotations * sub_rotations)
    return tuple((i - (sub_rotations - 1) / 2) * step for i in range(sub_rotations))


@dataclass(frozen=True)
class RotationFrames:
    """Geometry of the R orientations: F frames of rotated input x R/F steps inside each (module doc).

    Args:
        num_rotations: R.
        num_frames: F, dividing R. Without padding only exact quarter turns are allowed (F in 1, 2, 4).
        height, width: the heightmap size (square; the Q network needs a multiple of its feature_stride).
        padded: run the trunks on a zero-padded canvas (faithful mode) rather than on the map itself.
        angle_offset: radians added to every step angle (0: the R orientations themselves); Eq. 4's
            sub-rotations turn its templates by offsets between two orientations.
    """

    num_rotations: int
    num_frames: int
    height: int
    width: int
    padded: bool
    angle_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.num_rotations % self.num_frames:
            raise ValueError(f"num_frames={self.num_frames} must divide num_rotations={self.num_rotations}")
        if not self.padded and self.num_frames not in (1, 2, 4):
            raise ValueError(f"num_frames={self.num_frames} needs a padded canvas: allowed 1, 2, 4 without")
        if self.height != self.width:
            raise ValueError(f"heightmaps must be square to be rotated, got {self.height} x {self.width}")

    @classmethod
    def faithful(cls, num_rotations: int, height: int, width: int) -> "RotationFrames":
        return cls(num_rotations, num_rotations, height, width, padded=True)

    @classmethod
    def fast(cls, num_rotations: int, num_frames: int, height: int, width: int) -> "RotationFrames":
        return cls(num_rotations, num_frames, height, width, padded=False)

    @property
    def steps_per_frame(self) -> int:
        return self.num_rotations // self.num_frames

    @property
    def canvas(self) -> tuple[int, int]:
        """Size of each frame's image: the padded canvas in faithful mode, the map itself in fast."""
        if not self.padded:
            return self.height, self.width
        side = canvas_side(self.height, self.width, TRUNK_STRIDE)
        return side, side

    @property
    def frame_angles(self) -> list[float]:
        return [f * 2.0 * math.pi / self.num_frames for f in range(self.num_frames)]

    @property
    def step_angles(self) -> list[float]:
        return [self.angle_offset + s * 2.0 * math.pi / self.num_rotations for s in range(self.steps_per_frame)]

    def to_frames(self, x: torch.Tensor) -> torch.Tensor:
        """[N, C, H, W] -> [N, F, C, Hc, Wc]: frame f is the (padded) map rotated by -phi_f."""
        canvas = pad_center(x, *self.canvas)
        return torch.stack([rotate(canvas, -a) for a in self.frame_angles], dim=1)

    def from_frame(self, maps: torch.Tensor, frame: int) -> torch.Tensor:
        """[N, K, Hc, Wc] maps in the coordinates of frame ``frame`` -> [N, K, H, W] in the heightmap's."""
        return crop_center(rotate(maps, self.frame_angles[frame]), self.height, self.width)

    def from_frames(self, maps: torch.Tensor) -> torch.Tensor:
        """[N, F, K, Hc, Wc] maps in frame coordinates -> [N, F, K, H, W] in the heightmap frame."""
        return torch.stack([self.from_frame(maps[:, f], f) for f in range(self.num_frames)], dim=1)

    def points_in_frames(self, rows: torch.Tensor, cols: torch.Tensor):
        """Heightmap pixels (rows, cols) [N] -> their float (rows, cols) [N, F] in each frame's image."""
        canvas_h, canvas_w = self.canvas
        rows = rows.to(torch.float32) + (canvas_h - self.height) / 2
        cols = cols.to(torch.float32) + (canvas_w - self.width) / 2
        pairs = [rotate_points(rows, cols, -a, canvas_h, canvas_w) for a in self.frame_angles]
        return torch.stack([p[0] for p in pairs], dim=1), torch.stack([p[1] for p in pairs], dim=1)
