"""Play episodes with a policy and compute the paper's metrics.

Step counts (DESIGN.md): ``primitives`` counts every primitive; ``steps`` is the paper's "planning
steps", where a GRASP together with the PLACE that follows it counts once and each PUSH once. A
failed GRASP is not followed by a PLACE and counts as one step.

Two diagnostics beyond the paper's metrics say where a policy loses its episodes (they read the
simulator's privileged goal distances; the policy never sees them): ``placed_regrasps``, successful
GRASPs of an object that already lay within the completion threshold of its goal (wasted steps),
and ``place_errors``, the held object's distance to its goal after each PLACE.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from rearrange.envs.actions import Primitive, decode_action


@dataclass
class EpisodeRecord:
    scenario: str
    scenario_seed: int
    num_objects: int
    completed: bool
    terminated_reason: str  # 'completed', 'out_of_workspace', 'step_limit'
    primitives: int
    steps: int
    pushes: int
    grasps: int
    grasp_successes: int
    grasps_after_push: int
    grasp_successes_after_push: int
    placed_regrasps: int
    completion_threshold: float
    final_max_goal_error: float
    final_mean_goal_error: float
    total_reward: float
    wall_time_s: float
    actions: list[list[int]] = field(default_factory=list)  # (primitive, rotation, row, col) per step
    place_errors: list[float] = field(default_factory=list)  # metres, the held object's goal distance after each PLACE

    def to_dict(self) -> dict:
        return asdict(self)


def run_episode(env, policy: Callable, on_step: Callable | None = None) -> EpisodeRecord:
    """Reset ``env`` (the next seeded scenario) and play ``policy`` until done."""
    start = time.perf_counter()
    td = env.reset()
    counts = dict(primitives=0, steps=0, pushes=0, grasps=0, grasp_successes=0,
                  grasps_after_push=0, grasp_successes_after_push=0, placed_regrasps=0)
    actions, place_errors, total_reward, previous = [], [], 0.0, None
    threshold = env.config.rewards.completion_threshold
    while True:
        td = policy(td)
        primitive, rotation, row, col = (int(v) for v in decode_action(int(td["action"]), *env.action_shape[1:]))
        held_before = env.held_object
        td = env.step(td)
        nxt = td["next"]
        actions.append([primitive, rotation, row, col])
        total_reward += float(nxt["reward"])
        counts["primitives"] += 1
        if primitive == Primitive.PUSH:
            counts["pushes"] += 1
            counts["steps"] += 1
        elif primitive == Primitive.GRASP:
            ok = bool(nxt["grasp_success"])
            counts["grasps"] += 1
            counts["grasp_successes"] += ok
            counts["steps"] += 1  # the PLACE that follows a successful grasp adds nothing
            counts["placed_regrasps"] += int(env.grasped_placed_object)
            if previous == Primitive.PUSH:
                counts["grasps_after_push"] += 1
                counts["grasp_successes_after_push"] += ok
        elif held_before is not None:
            place_errors.append(float(env.goal_distances()[held_before]))
        previous = primitive
        if on_step is not None:
            on_step(td)
        if bool(nxt["done"]):
            break
        td = nxt
    if bool(nxt["completed"]):
        reason = "completed"
    elif bool(nxt["out_of_workspace"]):
        reason = "out_of_workspace"
    else:
        reason = "step_limit"
    return EpisodeRecord(
        scenario=env.config.scenario, scenario_seed=env.scenario.seed, num_objects=env.config.num_objects,
        completed=reason == "completed", terminated_reason=reason, total_reward=total_reward,
        final_max_goal_error=float(nxt["max_goal_error"]), final_mean_goal_error=float(nxt["mean_goal_error"]),
        completion_threshold=threshold, wall_time_s=time.perf_counter() - start, actions=actions,
        place_errors=place_errors, **counts)


def _rate(numerator: int, denominator: int) -> float | None:
    return numerator / denominator if denominator else None


def summarize(records: list[EpisodeRecord]) -> dict:
    """The paper's metrics over episodes: completion rate (with its standard error), mean planning
    steps and primitives over completed episodes (with std), GRASP success rate, GRASP-after-PUSH
    success rate; and the diagnostics of the module doc: the share of successful GRASPs that lifted an
    already placed object, and over all PLACEs the median goal distance of the placed object and the
    share within the completion threshold."""
    n = len(records)
    done = [r for r in records if r.completed]
    rate = len(done) / n if n else 0.0
    steps = np.array([r.steps for r in done], dtype=float)
    prims = np.array([r.primitives for r in done], dtype=float)
    grasps = sum(r.grasps for r in records)
    after = sum(r.grasps_after_push for r in records)
    successes = sum(r.grasp_successes for r in records)
    place_errors = np.array([e for r in records for e in r.place_errors], dtype=float)
    threshold = records[0].completion_threshold if n else 0.0
    return {
        "episodes": n,
        "completion_rate": rate,
        "completion_rate_stderr": float(np.sqrt(rate * (1 - rate) / n)) if n else 0.0,
        "mean_steps": float(steps.mean()) if len(steps) else None,
        "std_steps": float(steps.std()) if len(steps) else None,
        "mean_primitives": float(prims.mean()) if len(prims) else None,
        "std_primitives": float(prims.std()) if len(prims) else None,
        "grasp_success_rate": _rate(sum(r.grasp_successes for r in records), grasps),
        "grasp_after_push_success_rate": _rate(sum(r.grasp_successes_after_push for r in records), after),
        "placed_regrasp_rate": _rate(sum(r.placed_regrasps for r in records), successes),
        "median_place_error_m": float(np.median(place_errors)) if len(place_errors) else None,
        "place_within_threshold_rate": float(np.mean(place_errors < threshold)) if len(place_errors) else None,
        "out_of_workspace_episodes": sum(r.terminated_reason == "out_of_workspace" for r in records),
        "mean_wall_time_s": float(np.mean([r.wall_time_s for r in records])) if n else 0.0,
    }
