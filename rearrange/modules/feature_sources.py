"""What Eq. 4's template match and Eq. 3's similarity read: the shared trunks' features, or features of their own.

The paper's Fig. 2 has one pair of trunks (colour, depth) whose features every head reads:
``SharedTrunkFeatures``. A source of its own (``OwnFeatures``) gives an equation a separate
extractor, so that it compares something the PUSH and GRASP losses do not train:

- ``"frozen"``: a frozen copy of the trunks as they were built (their ``weights``, or the seeded
  random initialisation);
- ``"pixels"``: ``PixelFeatures``, the normalised heightmaps averaged over cells (no parameters),
  optionally with colour kernels (``QNetConfig.place_colour_levels``).

A source answers two questions the Q network asks, the same way in ``forward`` and in
``executed_values``:

- ``goal_features(shared, compute)``: the goal features Eq. 4 matches in, given the shared trunks'
  goal features ``shared`` and ``compute(extractor, observation, cache)``, which runs an extractor on
  an observation ("current", "goal") of the call;
- ``compared_maps(compute)``: what Eq. 3's similarity compares instead of the trunks' features:
  ``[]`` (the features themselves) or ``[current maps, goal maps]``.

``extractor`` is what runs on the pre-grasp view for Eq. 4's template, and ``own_features`` says
whether the source computes anything the shared trunks do not (``executed_plan.needed_views``).

``EQ4_FEATURE_SOURCES`` (``QNetConfig.place_features``) and ``EQ3_SIMILARITY_SOURCES``
(``QNetConfig.grasp_similarity_features``) name the sources for configs. A new source is a new
entry here, with its own test and a row in ``docs/ablations.md``.
"""

from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from rearrange.modules.backbones import FeatureExtractor, PixelFeatures
from rearrange.modules.config import QNetConfig
from rearrange.modules.feature_cache import FeatureCache

Extractor = FeatureExtractor | PixelFeatures
Compute = Callable[[Extractor, str, "FeatureCache | None"], torch.Tensor]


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

    def __init__(self, extractor: Extractor):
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
    """Eq. 4's ``"pixels"``: pooled heightmaps at ``place_pixel_stride`` (else the trunks' stride),
    with ``place_colour_levels`` colour kernels."""
    stride = config.place_pixel_stride or config.feature_stride
    return OwnFeatures(PixelFeatures(stride, torch.device(config.device), config.place_colour_levels))


def pooled_pixels_at_trunk_stride(config: QNetConfig, trunks: FeatureExtractor) -> OwnFeatures:
    """Eq. 3's ``"pixels"``: pooled heightmaps at the trunks' stride, so that s lines up with their cells."""
    return OwnFeatures(PixelFeatures(config.feature_stride, torch.device(config.device)))


def shared_trunks(config: QNetConfig, trunks: FeatureExtractor) -> SharedTrunkFeatures:
    return SharedTrunkFeatures(trunks)


EQ4_FEATURE_SOURCES = {"shared": shared_trunks, "frozen": frozen_trunk_copy, "pixels": pooled_pixels}
"""``QNetConfig.place_features`` -> the builder ``(config, trunks) -> source`` of what Eq. 4 matches in."""

EQ3_SIMILARITY_SOURCES = {"shared": shared_trunks, "pixels": pooled_pixels_at_trunk_stride}
"""``QNetConfig.grasp_similarity_features`` -> the builder of what Eq. 3's similarity compares."""
