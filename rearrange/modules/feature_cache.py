"""Reuse trunk features of inputs that rarely change (the goal, the pre-grasp view) between decisions.

Invalidation rule, per batch position: the cached features of sample n are reused if and only if
(1) the input of sample n is bit-identical (``torch.equal``-style, by content, not by pointer) to
the one they were computed from, (2) the batch size, shape, dtype and device are the same, and
(3) the trunk weights and buffers are the same tensors at the same version (an optimizer step,
``load_state_dict`` or a target-parameter swap all change that). Samples that fail (1) are
recomputed alone; failing (2) or (3) recomputes everything. ``clear()`` empties the cache.

Comparing content costs one pass over a [N, 4, H, W] tensor, negligible next to a trunk, and cannot
be fooled by the allocator reusing an address for a new goal.
"""

from __future__ import annotations

from typing import Callable, Hashable

import torch


class FeatureCache:
    """Per-sample memo of ``compute(inputs)`` keyed on the inputs' content and a weights key."""

    def __init__(self) -> None:
        self.hits = 0  # samples served from the cache
        self.misses = 0  # samples computed
        self.clear()

    def clear(self) -> None:
        self._inputs: torch.Tensor | None = None
        self._features: torch.Tensor | None = None
        self._weights_key: Hashable = None

    def __call__(
        self, inputs: torch.Tensor, compute: Callable[[torch.Tensor], torch.Tensor], weights_key: Hashable
    ) -> torch.Tensor:
        """Features of ``inputs`` [N, ...]: cached where still valid, ``compute(subset)`` elsewhere."""
        cached = self._inputs
        compatible = (
            cached is not None
            and weights_key == self._weights_key
            and cached.shape == inputs.shape
            and cached.dtype == inputs.dtype
            and cached.device == inputs.device
        )
        if not compatible:
            features = compute(inputs).detach()
            self._store(inputs, features, weights_key)
            self.misses += inputs.shape[0]
            return features
        stale = (inputs != cached).flatten(1).any(dim=1)
        n_stale = int(stale.sum())
        self.hits += inputs.shape[0] - n_stale
        self.misses += n_stale
        if n_stale == 0:
            return self._features
        # out of place, so that tensors handed out earlier never change under their holder
        features = self._features.clone()
        features[stale] = compute(inputs[stale]).detach()
        self._store(inputs, features, weights_key)
        return features

    def _store(self, inputs: torch.Tensor, features: torch.Tensor, weights_key: Hashable) -> None:
        self._inputs = inputs.detach().clone()
        self._features = features
        self._weights_key = weights_key
