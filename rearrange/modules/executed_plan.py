"""The executed-only planner: which Q maps, and which trunk views, the values at a batch of flat
actions need (``RearrangeQNetwork.executed_values``, what the loss trains with). Pure bookkeeping
over action indices: no tensors of features, no modules.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from rearrange.envs.actions import Primitive, decode_action


@dataclass(frozen=True)
class ExecutedMaps:
    """Which Q maps ``executed_values`` needs for a batch of actions. ``pixel[p][(s, k)]``: the PUSH
    or GRASP map of sample s at rotation k is read at [(position, row, col), ...]; ``place[s]``: sample
    s's whole PLACE map is read at [(position, k, row, col), ...]. ``position`` is the action's flat
    index in the [n, K] batch."""

    pixel: dict
    place: dict


def plan_executed_maps(actions: torch.Tensor, num_rotations: int, height: int, width: int) -> ExecutedMaps:
    """Group flat ``actions`` [n, K] by the map each one reads (``ExecutedMaps``)."""
    per_sample = actions.shape[1]
    primitive, rotation, row, col = (t.tolist() for t in decode_action(actions, num_rotations, height, width))
    pixel = {Primitive.PUSH: {}, Primitive.GRASP: {}}
    place = {}
    for s in range(actions.shape[0]):
        for a in range(per_sample):
            p, k, i, j = primitive[s][a], rotation[s][a], row[s][a], col[s][a]
            position = s * per_sample + a
            if p == Primitive.PLACE:
                place.setdefault(s, []).append((position, k, i, j))
            else:
                pixel[p].setdefault((s, k), []).append((position, i, j))
    return ExecutedMaps(pixel, place)


def needed_views(
    plan: ExecutedMaps,
    steps_per_frame: int,
    num_frames: int,
    *,
    push_reads_goal: bool,
    grasp_reads_goal: bool,
    place_has_own_trunks: bool,
) -> dict[str, set]:
    """The (sample, frame) views each observation's trunks must see for ``plan``: 'current' (every
    PUSH/GRASP map's frame), 'correlated' (those of the heads that read the goal: Eq. 3), 'place'
    (every frame of a PLACE sample: Eq. 4 pairs all of them) and 'goal' (the correlated views, and the
    PLACE views too when Eq. 4 reads the shared trunks)."""

    def frames_of(keys):
        return {(s, k // steps_per_frame) for s, k in keys}

    current = frames_of(plan.pixel[Primitive.PUSH]) | frames_of(plan.pixel[Primitive.GRASP])
    correlated = frames_of(plan.pixel[Primitive.GRASP]) if grasp_reads_goal else set()
    if push_reads_goal:
        correlated |= frames_of(plan.pixel[Primitive.PUSH])
    place = {(s, a) for s in plan.place for a in range(num_frames)}
    goal = correlated | (set() if place_has_own_trunks else place)
    return {"current": current, "correlated": correlated, "place": place, "goal": goal}
