"""What a PUSH or GRASP head makes of the goal before its FCN: nothing, or Eq. 3's subtraction.

A goal input is called as ``part(features, goal_features, *similarity_maps)`` and returns the features the FCN reads ([N, C, h, w]). The Q network asks each head's part which inputs
to gather with ``goal_inputs(gather)``: ``gather()`` returns the goal features and, where Eq. 3's
similarity has its own source (``feature_sources``), the two maps it compares.

- ``IgnoreGoal``: the paper's PUSH head, and GRASP with the Eq. 3 switch off;
- ``SubtractGoalMatch``: Eq. 3 (``correlation.grasp_correlation_subtraction``), the paper's GRASP.

``PUSH_GOAL_INPUTS`` names the PUSH head's part by ``Eq3Config.push``.
"""

from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from rearrange.modules.correlation import grasp_correlation_subtraction


class IgnoreGoal(nn.Module):
    """The goal is not looked at: the features pass unchanged."""

    reads_goal = False

    def goal_inputs(self, gather: Callable[[], list]) -> list:
        return []

    def forward(self, features, goal_features=None, *similarity_maps) -> torch.Tensor:
        return features


class SubtractGoalMatch(nn.Module):
    """Eq. 3: the features minus their similarity to the goal within ``window`` cells, times themselves.

    ``centred``: the similarity compares centred maps (``correlation.centre``). The similarity maps,
    when given, replace the features as what is compared (``Eq3Config.similarity``).
    """

    reads_goal = True

    def __init__(self, window: int = 3, centred: bool = True):
        super().__init__()
        self.window = window
        self.centred = centred

    def goal_inputs(self, gather: Callable[[], list]) -> list:
        return gather()

    def forward(self, features, goal_features=None, *similarity_maps) -> torch.Tensor:
        """``similarity_maps``: none (compare the features), (current, goal) maps to compare instead,
        or those and a (current, goal) gate pair whose similarity multiplies theirs; after a pair, a
        last single map [N, 1, h, w]: the blockers, where the similarity is 0 (``own_goals.UncontestedSimilarity``)."""
        if goal_features is None:
            raise ValueError("Eq. 3 (SubtractGoalMatch) needs the goal features")
        maps = [m for m in similarity_maps if m is not None]
        if len(maps) not in (0, 2, 3, 4, 5):
            raise ValueError(
                f"give 0, 2 or 4 similarity maps (pairs of current and goal), and after a pair one map of blockers; got {len(maps)}"
            )
        blockers = maps.pop() if len(maps) % 2 else None
        inputs = tuple(maps[:2]) or None
        gates = tuple(maps[2:]) or None
        return grasp_correlation_subtraction(
            features, goal_features, self.window, self.centred, inputs, gates, blockers
        )


def _ignore_goal(window: int, centred: bool) -> IgnoreGoal:
    return IgnoreGoal()


PUSH_GOAL_INPUTS = {False: _ignore_goal, True: SubtractGoalMatch}
"""``Eq3Config.push`` -> the builder ``(window, centred) -> part`` of the PUSH head's goal input:
off, the paper's PUSH head; on, Eq. 3 before PUSH too (this project's lever; docs/ablations.md)."""
