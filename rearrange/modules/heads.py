"""The three heads: PUSH and GRASP FCNs (paper Sec. III-B) and the PLACE head of Eq. 4 (Sec. III-C).

PUSH and GRASP are the paper's FCN: BatchNorm -> ReLU -> conv -> BatchNorm -> ReLU -> 1x1 conv, from
the concatenated trunk features to one Q value per feature cell, then bilinear upsampling to the
heightmap. Each call scores one orientation: the features are given in a frame where the action's
direction (push direction, gripper closing axis) is the +x axis; the Q network supplies the rotated
frames. GRASP first applies Eq. 3 (``grasp_correlation`` switch); what a head makes of the goal is a
part of ``rearrange.modules.goal_inputs``.

PLACE has no FCN: its Q map is Eq. 4 (template similarity minus depth occupancy) under a learnable
affine map ``scale * phi_place + bias`` (initialised to 1 and 0) that brings the unit-free Eq. 4 to
the scale of the PLACE reward; the trunks learn through the similarity when they are not frozen
(and when Eq. 4 reads the shared trunks, ``Eq4Config.features="shared"``).
"""

from __future__ import annotations

from dataclasses import replace

import torch
import torch.nn.functional as F
from torch import nn

from rearrange.modules.correlation import (
    FEATURE_NORMALISATIONS,
    depth_occupancy_correlation,
    forbidden_cells,
    occupancy_grid,
    own_goal_footprint,
    place_value_map,
    template_similarity,
)
from rearrange.modules.goal_inputs import IgnoreGoal, SubtractGoalMatch
from rearrange.modules.own_goals import BestMatch, OwnGoalEvidence
from rearrange.modules.place_templates import WindowTemplate
from rearrange.modules.place_values import NoResidual
from rearrange.modules.rotations import RotationFrames, rotation_angles, sample_patches, sub_rotation_offsets


class _PixelQHead(nn.Module):
    """BN -> ReLU -> Conv(k x k, C -> hidden) -> BN -> ReLU -> Conv(1x1, hidden -> 1), bias-free as VPG."""

    def __init__(self, in_channels: int, *, hidden: int = 64, kernel_size: int = 1, device=None):
        super().__init__()
        self.fcn = nn.Sequential(
            nn.BatchNorm2d(in_channels),
            nn.ReLU(),
            nn.Conv2d(in_channels, hidden, kernel_size, padding=kernel_size // 2, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU(),
            nn.Conv2d(hidden, 1, 1, bias=False),
        ).to(device)

    @staticmethod
    def _upsample(q: torch.Tensor, output_size) -> torch.Tensor:
        if output_size is None:
            return q
        return F.interpolate(q, size=tuple(output_size), mode="bilinear", align_corners=False)


class PushHead(_PixelQHead):
    """PUSH Q: features [N, C, h, w] -> [N, 1, h, w], or [N, 1, *output_size] upsampled bilinearly.

    ``goal_input``: a part of ``rearrange.modules.goal_inputs``; the default ``IgnoreGoal`` is the
    paper's PUSH head, which does not see the goal. ``SubtractGoalMatch`` applies Eq. 3 to PUSH too
    (``Eq3Config.push``), so that it can tell objects already at their goals (which a
    push would knock away) from the rest; ``forward`` then takes the goal features as its second argument.
    """

    def __init__(
        self,
        in_channels: int,
        *,
        hidden: int = 64,
        kernel_size: int = 1,
        device=None,
        goal_input: nn.Module | None = None,
    ):
        super().__init__(in_channels, hidden=hidden, kernel_size=kernel_size, device=device)
        self.goal_input = IgnoreGoal() if goal_input is None else goal_input

    def forward(
        self,
        features: torch.Tensor,
        goal_features: torch.Tensor | None = None,
        *similarity_maps: torch.Tensor,
        output_size=None,
    ) -> torch.Tensor:
        features = self.goal_input(features, goal_features, *similarity_maps)
        return self._upsample(self.fcn(features), output_size)


class GraspHead(_PixelQHead):
    """GRASP Q with Eq. 3: (current, goal features [N, C, h, w]) -> [N, 1, h, w] (or upsampled).

    ``grasp_correlation`` (the paper's ablation switch, switchable at any time) applies Eq. 3
    (``SubtractGoalMatch``, with a ``similarity_window`` x ``similarity_window`` tolerance; ``centred``:
    it compares centred maps) before the FCN; off, the goal is ignored.
    """

    def __init__(
        self,
        in_channels: int,
        *,
        hidden: int = 64,
        kernel_size: int = 1,
        grasp_correlation: bool = True,
        similarity_window: int = 3,
        device=None,
        centred: bool = True,
    ):
        super().__init__(in_channels, hidden=hidden, kernel_size=kernel_size, device=device)
        self.grasp_correlation = grasp_correlation
        self.goal_match = SubtractGoalMatch(similarity_window, centred)
        self._ignore_goal = IgnoreGoal()

    @property
    def goal_input(self) -> nn.Module:
        """Eq. 3's part while the switch is on, else ``IgnoreGoal``."""
        return self.goal_match if self.grasp_correlation else self._ignore_goal

    @property
    def similarity_window(self) -> int:
        return self.goal_match.window

    @property
    def centred(self) -> bool:
        return self.goal_match.centred

    def forward(
        self,
        features: torch.Tensor,
        goal_features: torch.Tensor | None = None,
        *similarity_maps: torch.Tensor,
        output_size=None,
    ) -> torch.Tensor:
        """``similarity_maps``: (current, goal) maps to compute Eq. 3's similarity from instead of the
        features (``Eq3Config.similarity``), and optionally a gate pair; none: the features."""
        features = self.goal_input(features, goal_features, *similarity_maps)
        return self._upsample(self.fcn(features), output_size)


PAPER_TEMPLATE = WindowTemplate()  # stateless: one instance serves every head


class PlaceHead(nn.Module):
    """PLACE Q of Eq. 4 for every yaw change k: -> [N, R, H, W].

    Inputs (F frames, see ``RotationFrames``; one unpadded frame if ``frames`` is None):
        grasp_features: pre-grasp observation's features [N, F, C, h, w] (or [N, C, h, w]);
        goal_features: goal features, same shape;
        grasp_pixel: int64 [N, 3] (rotation, row, col) of the grasp; only (row, col) is used: the
            template is cut there, and PLACE's k is the yaw change relative to the pre-grasp view;
        depth, goal_depth, grasp_depth: [N, 1, H, W] metres, for the occupancy term.

    Computation, for k = f * (R/F) + s and every pixel p:
        similarity_k(p) = mean over frames a of template_similarity(template of frame a turned by
        theta_s, goal features of frame a + f) brought back to the heightmap frame. With F = R (faithful)
        no crop is turned: the yaw change comes from pairing frames; with F = 1 it is all crop turning.
        Q_k(p) = scale * place_value_map(similarity_k(p), depth_occupancy_k(p), occupancy_weight) + bias
        + residual_k(p).
        ``centred``: templates and goal windows are cut from ``centre``-d feature maps.
        ``outside_forbidden``: cells beyond the heightmap count as forbidden in the occupancy term.
        ``template``: a part of ``rearrange.modules.place_templates`` (default ``WindowTemplate``, the
        paper's crop window): which pixels of the pre-grasp view the template and the footprint hold.
        ``residual``: a part of ``rearrange.modules.place_values`` added to the value (default
        ``NoResidual``, the paper's Eq. 4 alone; ``LearnedResidual`` learns from the PLACE loss).
        ``own_goal``: a part of ``rearrange.modules.own_goals`` (default ``BestMatch``): which of the
        template's matches the occupancy term takes for the held object's own goal, and forgives.
        ``sub_rotations`` n (odd): similarity_k is the best match over n template turns spread across
        one step, theta_k + (i - (n - 1) / 2) * 2 pi / (R n) (``sub_rotation_offsets``), so that a goal
        that lies between two of the R orientations still matches its own object in full (1: the paper's).

    Rotation semantics: rotating every input (and grasp_pixel) by a frame angle rotates each Q_k in
    the plane and leaves k unchanged (k is a change of yaw, not an absolute angle).
    """

    def __init__(
        self,
        num_rotations: int,
        *,
        crop_cells: int = 3,
        place_depth_correlation: bool = True,
        occupancy_height: float = 0.01,
        occupancy_stride: int = 4,
        goal_match_temperature: float = 0.02,
        goal_match_dilation: int = 1,
        device=None,
        centred: bool = True,
        outside_forbidden: bool = False,
        template: WindowTemplate = PAPER_TEMPLATE,
        occupancy_weight: float = 1.0,
        residual: nn.Module | None = None,
        sub_rotations: int = 1,
        own_goal=None,
    ):
        super().__init__()
        self.own_goal = BestMatch() if own_goal is None else own_goal
        self.num_rotations = num_rotations
        self.angle_offsets = sub_rotation_offsets(num_rotations, sub_rotations)
        self.template = template
        self.residual = NoResidual() if residual is None else residual  # place_values: a learned term, or none
        self.occupancy_weight = occupancy_weight
        self.outside_forbidden = outside_forbidden
        self.normalise = FEATURE_NORMALISATIONS[centred]  # what the template match compares
        self.crop_cells = crop_cells
        self.place_depth_correlation = place_depth_correlation
        self.occupancy_height = occupancy_height
        self.occupancy_stride = occupancy_stride
        self.goal_match_temperature = goal_match_temperature
        self.goal_match_dilation = goal_match_dilation
        self.scale = nn.Parameter(torch.ones((), device=device))
        self.bias = nn.Parameter(torch.zeros((), device=device))

    def forward(
        self,
        grasp_features,
        goal_features,
        grasp_pixel,
        depth,
        goal_depth,
        grasp_depth,
        frames: RotationFrames | None = None,
    ) -> torch.Tensor:
        if grasp_features.dim() == 4:
            grasp_features, goal_features = grasp_features.unsqueeze(1), goal_features.unsqueeze(1)
        height, width = depth.shape[-2:]
        if frames is None:
            frames = RotationFrames.fast(self.num_rotations, 1, height, width)
        if frames.num_rotations != self.num_rotations or grasp_features.shape[1] != frames.num_frames:
            raise ValueError(
                f"frames for R={frames.num_rotations}, F={frames.num_frames} do not match "
                f"R={self.num_rotations} and features with F={grasp_features.shape[1]}"
            )
        # which pixels of the pre-grasp view are the held object (None: the whole window), and the
        # depth its footprint is cut from
        held, held_depth = self.template.held_pixels(grasp_depth, depth, self.occupancy_height)
        similarity = self.similarity(grasp_features, goal_features, grasp_pixel, frames, held)
        occupancy = None
        if self.place_depth_correlation:
            # the footprint window covers the template's window on the heightmap
            window_px = self.crop_cells * frames.canvas[0] / grasp_features.shape[-2]
            evidence = None  # the best match needs nothing else: no second normalisation on its path
            if self.own_goal.needs_evidence:
                evidence = OwnGoalEvidence(
                    self.normalise(grasp_features),
                    self.normalise(goal_features),
                    held,
                    grasp_pixel,
                    frames,
                    self.crop_cells,
                )
            occupancy = self.depth_occupancy(
                similarity, grasp_pixel, depth, goal_depth, held_depth, window_px, evidence
            )
        residual = self.residual(similarity, occupancy, depth, goal_depth)
        return self.scale * place_value_map(similarity, occupancy, self.occupancy_weight) + self.bias + residual

    def similarity(
        self, grasp_features, goal_features, grasp_pixel, frames: RotationFrames, held: torch.Tensor | None = None
    ) -> torch.Tensor:
        """phi_similarity of Eq. 4: [N, F, C, h, w] x 2, [N, 3] -> [N, R, H, W] in [-1, 1]. ``held``
        [N, 1, H, W] in [0, 1] or None: the template part's held pixels, which its ``weigh`` turns
        into the template cells' weights. The best over the sub-rotations' template turns."""
        grasp_features, goal_features = self.normalise(grasp_features), self.normalise(goal_features)
        turned = [
            self.turned_similarity(
                grasp_features, goal_features, grasp_pixel, replace(frames, angle_offset=offset), held
            )
            for offset in self.angle_offsets
        ]
        return torch.stack(turned).amax(dim=0)

    def turned_similarity(
        self, grasp_features, goal_features, grasp_pixel, frames: RotationFrames, held: torch.Tensor | None
    ) -> torch.Tensor:
        """``similarity`` for templates turned by ``frames``' step angles (offset or not), on normalised features."""
        num_frames, cells = grasp_features.shape[1], grasp_features.shape[-2]
        canvas_h, canvas_w = frames.canvas
        pixels_per_cell = canvas_h / cells
        rows, cols = frames.points_in_frames(grasp_pixel[..., 1], grasp_pixel[..., 2])  # [N, F] pixels
        rows, cols = (rows + 0.5) / pixels_per_cell - 0.5, (cols + 0.5) / pixels_per_cell - 0.5  # cells
        # templates[:, a * steps + s]: frame a's crop around the grasp cell, content turned by theta_s
        templates = torch.cat(
            [
                sample_patches(grasp_features[:, a], rows[:, a], cols[:, a], self.crop_cells, frames.step_angles)
                for a in range(num_frames)
            ],
            dim=1,
        )  # [N, R, C, c, c]
        templates, masks = self.template.weigh(templates, held, grasp_features, frames, rows, cols, self.crop_cells)
        steps = frames.steps_per_frame
        k = torch.arange(self.num_rotations, device=templates.device)
        total = None
        for b in range(num_frames):
            # the match of frame a's template in goal frame b is yaw change ((b - a) mod F) * steps + s
            sim = template_similarity(templates, goal_features[:, b], masks)  # [N, R(a, s), h, w] in frame b
            sim = F.interpolate(sim, size=(canvas_h, canvas_w), mode="bilinear", align_corners=False)
            sim = frames.from_frame(sim, b)  # [N, R(a, s), H, W] in the heightmap frame
            source = ((b - k // steps) % num_frames) * steps + k % steps  # (a, s) index giving yaw change k
            sim = sim[:, source]
            total = sim if total is None else total + sim
        return total / num_frames

    def depth_occupancy(
        self,
        similarity,
        grasp_pixel,
        depth,
        goal_depth,
        grasp_depth,
        window_px: float,
        evidence: OwnGoalEvidence | None = None,
    ) -> torch.Tensor:
        """phi_depth of Eq. 4 (module doc of ``correlation``): -> [N, R, H, W] in [0, 1]. ``evidence``:
        what the own-goal part may look at (``forward`` gives it; ``BestMatch`` needs none)."""
        stride = self.occupancy_stride
        height, width = depth.shape[-2:]
        current = occupancy_grid(depth, self.occupancy_height, stride)
        goal = occupancy_grid(goal_depth, self.occupancy_height, stride)
        held = occupancy_grid(grasp_depth, self.occupancy_height, stride)
        size = max(1, int(round(window_px / stride)))
        size += 1 - size % 2  # odd, so that it has a centre cell
        rows = (grasp_pixel[..., 1].to(torch.float32) + 0.5) / stride - 0.5
        cols = (grasp_pixel[..., 2].to(torch.float32) + 0.5) / stride - 0.5
        angles = rotation_angles(self.num_rotations)  # footprint turned by the yaw change theta_k
        footprints = sample_patches(held, rows, cols, size, angles)[:, :, 0]  # [N, R, m, m]
        grid_similarity = F.adaptive_avg_pool2d(similarity, current.shape[-2:])
        # no gradient through where the own goal is: the occupancy term is a fixed function of depth
        with torch.no_grad():
            located, found = self.own_goal(grid_similarity.detach(), footprints, evidence)
        own_goal = own_goal_footprint(located, footprints, self.goal_match_temperature, self.goal_match_dilation)
        own_goal = own_goal * found.view(-1, 1, 1, 1)  # no own goal in sight: every goal cell is another's
        forbidden = forbidden_cells(current, goal, own_goal)
        occupancy = depth_occupancy_correlation(footprints, forbidden, outside=float(self.outside_forbidden))
        return F.interpolate(occupancy, size=(height, width), mode="bilinear", align_corners=False)
