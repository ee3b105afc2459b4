"""What the PLACE head adds to Eq. 4 under its affine map: nothing (the paper's), or a learned term.

``PlaceHead`` computes Q_k(p) = scale * phi_k(p) + bias + residual_k(p), phi = Eq. 4
(``correlation.place_value_map``). The residual is a part (``Eq4Config.value``):

- ``NoResidual`` (``"eq4"``, the paper's head here): the PLACE argmax is Eq. 4's, whatever the PLACE
  loss does to the two scalars (short of turning the scale negative);
- ``LearnedResidual`` (``"learned"``): a small MLP shared by every pixel and rotation (1 x 1
  convolutions: a shifted input shifts its Q map; no per-pixel parameters) over what Eq. 4 knows at
  (k, p): its similarity and occupancy term, and the current and goal heights at p. Its last layer
  starts at zero, so a new network places as Eq. 4 does until the PLACE loss (the Eq. 1 reward)
  moves it.

Both are called as ``residual(similarity, occupancy, depth, goal_depth)`` with similarity and
occupancy [N, R, H, W] (occupancy None when Eq. 4's depth term is switched off) and the heights
[N, 1, H, W] in metres, and return [N, R, H, W] (or a scalar zero).
"""

from __future__ import annotations

import torch
from torch import nn

HEIGHT_SCALE_M = 0.03  # heights enter the MLP in units of a typical object's


class NoResidual(nn.Module):
    """The paper's PLACE value: Eq. 4 under the affine map alone."""

    def forward(self, similarity, occupancy, depth, goal_depth) -> torch.Tensor:
        return similarity.new_zeros(())


class LearnedResidual(nn.Module):
    """A per-pixel MLP over (similarity, occupancy, height, goal height), shared by every pixel and k."""

    inputs = 4

    def __init__(self, hidden: int = 16, device=None):
        super().__init__()
        self.mlp = nn.Sequential(nn.Conv2d(self.inputs, hidden, 1), nn.ReLU(), nn.Conv2d(hidden, 1, 1)).to(device)
        nn.init.zeros_(self.mlp[-1].weight)  # starts as Eq. 4
        nn.init.zeros_(self.mlp[-1].bias)

    def forward(self, similarity, occupancy, depth, goal_depth) -> torch.Tensor:
        n, rotations, height, width = similarity.shape
        if occupancy is None:  # Eq. 4's depth term switched off: nothing is known to be occupied
            occupancy = torch.zeros_like(similarity)
        heights = [(d / HEIGHT_SCALE_M).expand(n, rotations, height, width) for d in (depth, goal_depth)]
        x = torch.stack([similarity, occupancy, *heights], dim=2)  # [N, R, 4, H, W]
        return self.mlp(x.flatten(0, 1)).view(n, rotations, height, width)


def _learned(device=None) -> LearnedResidual:
    return LearnedResidual(device=device)


def _none(device=None) -> NoResidual:
    return NoResidual()


PLACE_VALUE_PARTS = {"eq4": _none, "learned": _learned}
"""``Eq4Config.value`` -> the builder ``(device) -> residual`` (``rearrange.modules.config.PLACE_VALUES``)."""
