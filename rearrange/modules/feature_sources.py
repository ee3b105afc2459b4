"""What Eq. 4's template match and Eq. 3's similarity read: the shared trunks' features, or features of their own.

The paper's Fig. 2 has one pair of trunks (colour, depth) whose features every head reads:
``SharedTrunkFeatures``. A source of its own (``OwnFeatures``) gives an equation a separate
extractor, so that it compares something the PUSH and GRASP losses do not train:

- ``"frozen"``: a frozen copy of the trunks as they were built (their ``weights``, or the seeded
  random initialisation);
- ``"pixels"``: ``PixelFeatures``, the normalised heightmaps averaged over cells (no parameters),
  optionally with colour kernels (``Eq4Config.colour_levels``).

A source answers two questions the Q network asks, the same way in ``forward`` and in
``executed_values``:

- ``goal_features(shared, compute)``: the goal features Eq. 4 matches in, given the shared trunks'
  goal features ``shared`` and ``compute(extractor, observation, cache)``, which runs an extractor on
  an observation ("current", "goal") of the call;
- ``compared_maps(compute)``: what Eq. 3's similarity compares instead of the trunks' features:
  ``[]`` (the features themselves) or ``[current maps, goal maps]``.

``extractor`` is what runs on the pre-grasp view for Eq. 4's template, and ``own_features`` says
whether the source computes anything the shared trunks do not (``executed_plan.needed_views``).

``EQ4_FEATURE_SOURCES`` (``Eq4Config.features``) and ``EQ3_SIMILARITY_SOURCES``
(``Eq3Config.similarity``) name the sources for configs. A new source is a new
entry here, with its own test and a row in ``docs/ablations.md``.
"""

from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from rearrange.modules.backbones import FeatureExtractor, PixelFeatures
from rearrange.modules.config import QNetConfig
from rearrange.modules.feature_cache import FeatureCache

Compute = Callable[[nn.Module, str, "FeatureCache | None"], torch.Tensor]


class SharedTrunkFeatures(nn.Module):
    """The paper's: the equation reads the features of the trunks that all heads share and train.

    Holds the trunks without registering them (the Q network owns them), so it adds no state-dict keys.
    """

    own_features = False

    def __init__(self, trunks: FeatureExtractor):
        super().__init__()
        self._trunks = (trunks,)

    @property
    def extractor(self) -> FeatureExtractor:
        return self._trunks[0]

    def goal_features(self, shared: torch.Tensor, compute: Compute) -> torch.Tensor:
        return shared

    def compared_maps(self, compute: Compute) -> list:
        return []

    def reset(self) -> None:
        """Nothing of its own to forget: the Q network resets the shared trunks."""


class OwnFeatures(nn.Module):
    """An extractor of the equation's own (a frozen trunk copy, or ``PixelFeatures``), with a goal cache.

    Its goal features are cached in fast mode even while the network trains, as they are
    deterministic and need no gradient (``RearrangeQNetwork._may_cache``).
    """

    own_features = True

    def __init__(self, extractor: nn.Module):
        super().__init__()
        self.extractor = extractor
        self.goal_cache = FeatureCache()

    def goal_features(self, shared: torch.Tensor, compute: Compute) -> torch.Tensor:
        return compute(self.extractor, "goal", self.goal_cache)

    def compared_maps(self, compute: Compute) -> list:
        return [compute(self.extractor, "current", None), compute(self.extractor, "goal", self.goal_cache)]

    def reset(self) -> None:
        """Forget the cached goal features; a trunk copy re-reads its weights (``Trunk.weights_changed``)."""
        self.extractor.weights_changed()
        self.goal_cache.clear()


def frozen_trunk_copy(config: QNetConfig, trunks: FeatureExtractor) -> OwnFeatures:
    """``"frozen"``: a copy of ``trunks`` as they are now (just built), never trained."""
    copy = FeatureExtractor(config.backbone, None, True, torch.device(config.device), config.feature_stride)
    copy.load_state_dict(trunks.state_dict())
    return OwnFeatures(copy)


def pooled_pixels(config: QNetConfig, trunks: FeatureExtractor) -> OwnFeatures:
    """Eq. 4's ``"pixels"``: pooled heightmaps at ``eq4.pixel_stride`` (else the trunks' stride),
    with ``eq4.colour_levels`` colour and ``eq4.height_levels`` height kernels."""
    stride = config.eq4.pixel_stride or config.feature_stride
    device = torch.device(config.device)
    return OwnFeatures(PixelFeatures(stride, device, config.eq4.colour_levels, config.eq4.height_levels))


def pooled_pixels_at_trunk_stride(config: QNetConfig, trunks: FeatureExtractor) -> OwnFeatures:
    """Eq. 3's ``"pixels"``: pooled heightmaps at the trunks' stride, so that s lines up with their cells."""
    return OwnFeatures(PixelFeatures(config.feature_stride, torch.device(config.device)))


class HeightProfiles(nn.Module):
    """Where a cell holds an object, the layout of heights around it: [N, 1 + k^2, h, w].

    For each ``stride``-pixel cell whose mean height is above ``SHAPE_MIN_HEIGHT_M``: g = (1, h) with
    h the heights of the ``cells`` x ``cells``-cell neighbourhood around it at ``resolution``-pixel
    steps (k = cells * stride / resolution; outside the map counts as the table); elsewhere
    g = (1, 0, ..., 0). The raw cosine of two such vectors is 1 between two table cells and, between
    two object cells, about the cosine of their height layouts: an object's footprint outline, which
    two objects of one colour and height do not share."""

    def __init__(self, stride: int, cells: int = 3, resolution: int = 4, device=None):
        super().__init__()
        if stride % resolution:
            raise ValueError(f"HeightProfiles resolution={resolution} must divide stride={stride}")
        self.stride, self.cells, self.resolution = stride, cells, resolution

    def is_deterministic(self) -> bool:
        return True

    def weights_changed(self) -> None:
        """No weights to re-read."""

    def state_key(self) -> tuple:
        return ("height profiles", self.stride, self.cells, self.resolution)

    def forward(self, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        heights = nn.functional.avg_pool2d(depth.clamp_min(0.0), self.resolution) / SHAPE_HEIGHT_SCALE_M
        side, step = self.cells * self.stride // self.resolution, self.stride // self.resolution
        profiles = nn.functional.unfold(heights, side, padding=(side - step) // 2, stride=step)
        cell_height = nn.functional.avg_pool2d(depth, self.stride)  # [N, 1, h, w]
        profiles = profiles.view(*cell_height.shape[:1], side * side, *cell_height.shape[-2:])
        return torch.cat([torch.ones_like(cell_height), profiles * (cell_height > SHAPE_MIN_HEIGHT_M)], dim=1)


SHAPE_HEIGHT_SCALE_M = 0.03  # heights in units of a typical object's (the scale does not change a cosine)
SHAPE_MIN_HEIGHT_M = 0.01  # a cell whose mean height is above this holds an object


class ShapeGatedFeatures(nn.Module):
    """Eq. 3's similarity as the product of two: of ``extractor``'s maps (as ``OwnFeatures``) and,
    uncentred, of ``gate``'s (``HeightProfiles``): ``compared_maps`` gives all four, and
    ``correlation.grasp_correlation_subtraction`` multiplies the two similarities."""

    own_features = True

    def __init__(self, extractor: nn.Module, gate: nn.Module):
        super().__init__()
        self.extractor, self.gate = extractor, gate
        self.goal_cache, self.gate_goal_cache = FeatureCache(), FeatureCache()

    def goal_features(self, shared: torch.Tensor, compute: Compute) -> torch.Tensor:
        return compute(self.extractor, "goal", self.goal_cache)

    def compared_maps(self, compute: Compute) -> list:
        return [
            compute(self.extractor, "current", None),
            compute(self.extractor, "goal", self.goal_cache),
            compute(self.gate, "current", None),
            compute(self.gate, "goal", self.gate_goal_cache),
        ]

    def reset(self) -> None:
        self.goal_cache.clear()
        self.gate_goal_cache.clear()


def pixels_gated_by_shape(config: QNetConfig, trunks: FeatureExtractor) -> ShapeGatedFeatures:
    """Eq. 3's ``"pixel_shapes"``: ``"pixels"``' similarity times the height profiles' (3 x 3 cells)."""
    device = torch.device(config.device)
    return ShapeGatedFeatures(
        PixelFeatures(config.feature_stride, device), HeightProfiles(config.feature_stride, 3, 4, device)
    )


def pixels_with_height_kernels(config: QNetConfig, trunks: FeatureExtractor) -> OwnFeatures:
    """Eq. 3's ``"pixel_heights"``: ``"pixels"`` with each pixel's height as its responses to 7 height
    kernels (``backbones.height_kernels``), so that an object on another's goal matches it only where
    their heights agree to about a centimetre, in one colour too."""
    return OwnFeatures(PixelFeatures(config.feature_stride, torch.device(config.device), None, 7))


def height_kernels_gated_by_shape(config: QNetConfig, trunks: FeatureExtractor) -> ShapeGatedFeatures:
    """Eq. 3's ``"pixel_shape_heights"``: ``"pixel_heights"``' similarity times the height profiles'."""
    device = torch.device(config.device)
    return ShapeGatedFeatures(
        PixelFeatures(config.feature_stride, device, None, 7), HeightProfiles(config.feature_stride, 3, 4, device)
    )


def shared_trunks(config: QNetConfig, trunks: FeatureExtractor) -> SharedTrunkFeatures:
    return SharedTrunkFeatures(trunks)


EQ4_FEATURE_SOURCES = {"shared": shared_trunks, "frozen": frozen_trunk_copy, "pixels": pooled_pixels}
"""``Eq4Config.features`` -> the builder ``(config, trunks) -> source`` of what Eq. 4 matches in."""

EQ3_SIMILARITY_SOURCES = {
    "shared": shared_trunks,
    "pixels": pooled_pixels_at_trunk_stride,
    "pixel_shapes": pixels_gated_by_shape,
    "pixel_heights": pixels_with_height_kernels,
    "pixel_shape_heights": height_kernels_gated_by_shape,
}
"""``Eq3Config.similarity`` -> the builder of what Eq. 3's similarity compares."""
