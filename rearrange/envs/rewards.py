"""Rewards, success signals and completion (docs/conventions.md, "Rewards and labels"; every number is a
``RewardConfig`` field)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RewardConfig:
    grasp_success: float = 1.0  # GRASP reward when an object is held after the lift
    # ... when the object lifted already lay within completion_threshold of its goal. The paper's
    # reward does not tell such grasps apart (1.0, the default); with gamma = 0 that teaches the GRASP
    # head to pick up placed objects as eagerly as misplaced ones, against Eq. 3's intent. 0.0 labels
    # them as what they are for the task, wasted steps.
    grasp_placed: float = 1.0
    push_success: float = 0.5  # PUSH reward when the depth heightmap changed
    # ... when that push also knocked an object that lay within completion_threshold of its goal off
    # it, or pushed an object out of the workspace. The paper's reward does not tell such pushes apart
    # (0.5, the default); the failure causes show them as the CPU recipe's main loss (docs/reproduction.md),
    # and with gamma = 0 only the immediate reward can tell the PUSH head that they undo work.
    push_harmful: float = 0.5
    # ... when the push singulated nothing (``push_singulated``): no object that it moved had a
    # neighbour within ``clutter_radius`` before and got farther from it. The paper uses PUSH "only to
    # singulate cluttered objects"; its reward pays for any depth change (0.5, the default), which in
    # spread-out scenes pays for pushes that do no work (the ``push_no_progress`` failures). 0.0 pays
    # only for the pushes the paper means.
    push_idle: float = 0.5
    clutter_radius: float = 0.08  # m between object centres (x, y): closer neighbours are in clutter
    push_min_pixels: int = 300  # VPG's rule: at least this many 2 mm pixels (12 cm^2) changed ...
    push_min_change: float = 0.01  # ... by more than 1 cm ...
    push_max_change: float = 0.30  # ... and less than 30 cm
    completion_threshold: float = 0.05  # every object within 5 cm of its goal

    def __post_init__(self):
        for name in (
            "grasp_success",
            "grasp_placed",
            "push_success",
            "push_harmful",
            "push_idle",
            "clutter_radius",
            "push_min_change",
            "push_max_change",
            "completion_threshold",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise ValueError(f"{name}={value!r} must be a finite number")
        if self.clutter_radius <= 0:
            raise ValueError(f"clutter_radius={self.clutter_radius!r} must be > 0 (metres)")
        if self.completion_threshold <= 0:
            raise ValueError(f"completion_threshold={self.completion_threshold!r} must be > 0 (metres)")
        if self.push_min_pixels < 1:
            raise ValueError(f"push_min_pixels={self.push_min_pixels!r} must be >= 1")
        if not 0 <= self.push_min_change < self.push_max_change:
            raise ValueError(
                f"need 0 <= push_min_change < push_max_change, got {self.push_min_change!r}, {self.push_max_change!r}"
            )


def goal_distances(positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """[N] Euclidean distance (m) of each object's position to its goal position."""
    return np.linalg.norm(np.asarray(positions) - np.asarray(goals), axis=-1)


def place_reward(prev_distances: np.ndarray, distances: np.ndarray) -> float:
    """Eq. 1, the PLACE reward: ``r_t = (sum_i d_i^{t-1} - sum_i d_i^t) / N``.

    Positive when the objects moved closer to their goals. (The printed equation has the opposite
    sign; the paper's text says positive means closer, and we follow the text.) ``d^{t-1}`` is taken
    before the GRASP that picked the object, so that the reward measures the pick-and-place, not
    the carry from the rest pose.

    Args:
        prev_distances, distances: [N] goal distances (m) before and after.
    """
    prev_distances, distances = np.asarray(prev_distances), np.asarray(distances)
    return float((prev_distances.sum() - distances.sum()) / len(distances))


def depth_changed(
    before: np.ndarray, after: np.ndarray, config: RewardConfig = RewardConfig(), resolution: float = 0.002
) -> bool:
    """VPG's PUSH success rule: more than ``push_min_pixels`` heightmap pixels whose height changed
    by between ``push_min_change`` and ``push_max_change`` metres.

    ``push_min_pixels`` counts VPG's 2 mm pixels; at another ``resolution`` (metres per pixel) the
    count is scaled so that the rule asks for the same changed area (12 cm^2 by default)."""
    diff = np.abs(np.asarray(after) - np.asarray(before))
    changed = (diff > config.push_min_change) & (diff < config.push_max_change)
    return int(changed.sum()) > config.push_min_pixels * (0.002 / resolution) ** 2


SINGULATION_MIN_MOVE = 0.01  # m: an object moved by a push (x, y) and a neighbour gap that grew


def push_singulated(before: np.ndarray, after: np.ndarray, clutter_radius: float) -> bool:
    """Did a PUSH singulate: did some object that it moved, and that had a neighbour within
    ``clutter_radius`` (centre to centre, x, y) before, end farther from its nearest neighbour?

    "Moved" and "farther" both mean by more than ``SINGULATION_MIN_MOVE``. Shapes: before, after
    [N, 3] object positions (m); a scene of one object has nothing to singulate.
    """
    before, after = np.asarray(before, dtype=float)[:, :2], np.asarray(after, dtype=float)[:, :2]
    if len(before) < 2:
        return False

    def nearest_gap(points):
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)
        np.fill_diagonal(gaps, np.inf)
        return gaps.min(axis=1)

    gap_before, gap_after = nearest_gap(before), nearest_gap(after)
    moved = np.linalg.norm(after - before, axis=-1) > SINGULATION_MIN_MOVE
    freed = (gap_before < clutter_radius) & (gap_after > gap_before + SINGULATION_MIN_MOVE)
    return bool((moved & freed).any())


@dataclass(frozen=True)
class StepFacts:
    """What a primitive's reward is decided from (``step_reward``), as the env measured it."""

    grasped: bool = False  # GRASP: an object is held after the lift
    grasped_placed: bool = False  # GRASP: the lifted object lay within the completion threshold of its goal
    depth_changed: bool = False  # PUSH: VPG's rule (``depth_changed``)
    harmful: bool = False  # PUSH: knocked a placed object off its goal, or an object out of the workspace
    singulated: bool = False  # PUSH: ``push_singulated``
    place_progress: float = 0.0  # PLACE: Eq. 1 (``place_reward``)


def step_reward(primitive: int, facts: StepFacts, rewards: RewardConfig) -> float:
    """The reward table, the one place that picks each primitive's reward (``RearrangeEnv.step`` and
    hindsight relabelling both call it). ``primitive``: a ``rearrange.envs.actions.Primitive``.

    - PUSH: 0 unless the depth heightmap changed; then ``push_harmful`` if it was harmful, else
      ``push_success`` if it singulated, else ``push_idle`` (the paper pays 0.5 for any change);
    - GRASP: 0 unless an object is held; then ``grasp_placed`` if that object lay at its goal, else
      ``grasp_success``;
    - PLACE: Eq. 1.
    """
    from rearrange.envs.actions import Primitive  # (imports torch: not at this light module's top)

    if primitive == Primitive.PUSH:
        if not facts.depth_changed:
            return 0.0
        if facts.harmful:
            return rewards.push_harmful
        return rewards.push_success if facts.singulated else rewards.push_idle
    if primitive == Primitive.GRASP:
        if not facts.grasped:
            return 0.0
        return rewards.grasp_placed if facts.grasped_placed else rewards.grasp_success
    return facts.place_progress


def is_completed(distances: np.ndarray, threshold: float) -> bool:
    """Completion (Sec. IV-B): the maximum goal distance is below ``threshold``."""
    return bool(len(distances) == 0 or np.max(distances) < threshold)
