"""Play episodes with a policy and compute the paper's metrics.

Step counts: ``primitives`` counts every primitive; ``steps`` is the paper's "planning steps",
where a GRASP together with the PLACE that follows it counts once and each PUSH once. A failed
GRASP is not followed by a PLACE and counts as one step.

Everything is computed from the episode's TensorDict (``[T]`` steps, as ``env.rollout`` returns
them): a rollout, a collector's batch or ``run_episode`` give the same record
(``record_from_episode``). Beyond the paper's metrics it reads the privileged keys (object and goal
positions, the held object), which the policy never sees, for the diagnostics: ``placed_regrasps``
(successful GRASPs of an object already within the completion threshold of its goal: wasted
steps), ``put_backs`` (PLACEs that left the object where its GRASP had lifted it: two wasted
primitives), ``place_errors`` (the held object's distance to its goal after each PLACE) and the
episode's ``failure_cause`` (``rearrange.evaluation.failures``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np
import torch
from tensordict import TensorDictBase

from rearrange.envs.actions import decode_action
from rearrange.envs.play import play
from rearrange.envs.tally import PrimitiveTally
from rearrange.envs.torchrl_env import OUTCOME_KEYS, PRIVILEGED_KEYS

from .failures import LOOP_REPEATS, NEAR_FACTOR, count_causes, episode_facts, failure_cause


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
    unreached_motions: int  # primitives whose motion stopped short of a target (reported, not ignored)
    completion_threshold: float
    final_max_goal_error: float
    final_mean_goal_error: float
    total_reward: float
    wall_time_s: float
    failure_cause: str | None = None  # one of FAILURE_CAUSES; None when completed
    # PLACEs that left the object where its GRASP had lifted it (episode_facts); None: not counted
    # (an episode never played, or a record written before the count existed)
    put_backs: int | None = None
    scene: str | None = None  # the scene file's name (its stem) when the episode played one
    robot: str | None = None  # the robot the episode was played with (None: a record written before it was kept)
    trained_on: str | None = None  # the robot a trained policy learned with (None: a scripted policy)
    actions: list[list[int]] = field(default_factory=list)  # (primitive, rotation, row, col) per step
    place_errors: list[float] = field(default_factory=list)  # metres, the held object's goal distance after each PLACE
    diagnostics: dict = field(default_factory=dict)  # the facts the failure cause was decided from

    def to_dict(self) -> dict:
        return asdict(self)


# what a record is computed from: the action, the privileged keys before and after each step, the outcome
EPISODE_KEYS = (
    "action",
    *PRIVILEGED_KEYS,
    *(("next", k) for k in (*PRIVILEGED_KEYS, "reward", "done", "terminated", "truncated", *OUTCOME_KEYS)),
)


def end_reason(last_next: TensorDictBase) -> str:
    """Why an episode ended, from its last step's ``next``: 'completed', 'out_of_workspace' or
    'step_limit' (truncation)."""
    if bool(last_next["completed"].item()):
        return "completed"
    if bool(last_next["out_of_workspace"].item()):
        return "out_of_workspace"
    return "step_limit"


def record_from_episode(
    episode: TensorDictBase,
    action_shape: tuple[int, int, int],
    threshold: float,
    scenario: str,
    scenario_seed: int,
    wall_time_s: float = 0.0,
    scene: str | None = None,
    robot: str | None = None,
) -> EpisodeRecord:
    """The ``EpisodeRecord`` of a ``[T]`` episode TensorDict (one reset to its first ``done``)."""
    actions = [[int(v) for v in decode_action(int(a), *action_shape)] for a in episode["action"]]
    grasp_success = episode["next", "grasp_success"].reshape(-1).tolist()
    push_success = episode["next", "push_success"].reshape(-1).tolist()
    tally, previous = PrimitiveTally(), None
    for (primitive, *_), grasp_ok, push_ok in zip(actions, grasp_success, push_success):
        tally.add(primitive, grasp_ok, push_ok, previous)
        previous = primitive
    facts = episode_facts(episode, action_shape, threshold)
    last = episode[-1]["next"]
    reason = end_reason(last)
    return EpisodeRecord(
        scenario=scenario,
        scenario_seed=scenario_seed,
        num_objects=int(episode[0]["object_mask"].sum()),
        completed=reason == "completed",
        terminated_reason=reason,
        primitives=len(actions),
        placed_regrasps=facts["placed_regrasps"],
        completion_threshold=threshold,
        unreached_motions=int(episode["next", "motion_unreached"].sum()),
        final_max_goal_error=float(last["max_goal_error"].item()),
        final_mean_goal_error=float(last["mean_goal_error"].item()),
        total_reward=float(episode["next", "reward"].sum()),
        wall_time_s=wall_time_s,
        failure_cause=failure_cause(facts),
        put_backs=facts["put_backs"],
        scene=scene,
        robot=robot,
        actions=actions,
        place_errors=facts["place_errors"],
        diagnostics={
            k: facts[k]
            for k in (
                "failed_grasps",
                "disturbed_placed",
                "push_progress_m",
                "misplaced",
                "blocked_goals",
                "never_lifted",
                "final_distances",
                "longest_repeat",
                "lookalike_misplaced",
                "lookalike_objects",
                "places_at_other_goal",
                "places_at_lookalike_goal",
            )
        },
        **tally.counts(),
    )


def run_episode(env, policy: Callable, observer=None) -> EpisodeRecord:
    """Reset ``env`` (the next seeded scenario) and play ``policy`` until done (``rearrange.envs.play``,
    the one stepping loop): the episode loop of evaluation, the protocol and the demo.

    ``observer`` (e.g. ``rearrange.visualization.EpisodeVideo``) may have ``on_reset(td)`` (the
    first observation), ``on_action(td)`` (the chosen ``action``, before the primitive runs) and
    ``on_step(td)`` (the step's TensorDict with its ``next``)."""
    start = time.perf_counter()
    # no heightmaps: an episode stays small
    steps = [step.select(*EPISODE_KEYS) for step, _ in play(env, policy, observer=observer)]
    return record_from_episode(
        torch.stack(steps, 0),
        tuple(env.action_shape[1:]),
        env.completion_threshold,
        env.scenario.kind,
        env.scenario.seed,
        wall_time_s=time.perf_counter() - start,
        scene=env.scenario.name,
        robot=env.config.robot,
    )


def play_seed(env, policy: Callable, seed: int, video_path=None) -> EpisodeRecord:
    """Play the scenario with seed ``seed`` (an episode depends on its seed alone, not on what the env
    played before). With ``video_path``, a failed episode is written there as a video in the demo's
    layout, one frame per primitive."""
    from rearrange.visualization import EpisodeVideo

    env.set_seed(int(seed))
    video = EpisodeVideo(env, motion_every=None) if video_path is not None else None
    record = run_episode(env, policy, observer=video)
    if video is not None and not record.completed:
        video.write(
            video_path,
            f"seed {record.scenario_seed}: {record.terminated_reason} "
            f"after {record.primitives} primitives, cause {record.failure_cause}",
            fps=2,
        )
    return record


def run_episodes(
    env,
    policy: Callable,
    episodes: int,
    video_failures: int = 0,
    video_path: Callable | None = None,
    progress: str | None = None,
) -> list[EpisodeRecord]:
    """Play ``episodes`` episodes in this process: the env's next seeds. The first ``video_failures``
    failed ones are written as videos to ``video_path(scenario_seed)``; ``progress`` is the label of
    a progress bar (None: no bar). (``rearrange.evaluation.parallel.play_jobs`` plays the same
    episodes on several processes.)"""
    from tqdm import tqdm

    first = env.next_scenario_seed
    records = []
    for seed in tqdm(range(first, first + episodes), desc=progress, unit="ep", disable=progress is None):
        failed = sum(not r.completed for r in records)
        path = video_path(seed) if video_path is not None and failed < video_failures else None
        records.append(play_seed(env, policy, seed, video_path=path))
    return records


def _rate(numerator: int, denominator: int) -> float | None:
    return numerator / denominator if denominator else None


def summarize(records: list[EpisodeRecord]) -> dict:
    """The paper's metrics over episodes: completion rate (with its standard error), mean planning
    steps and primitives over completed episodes (with std), GRASP success rate, GRASP-after-PUSH
    success rate; and the diagnostics of the module doc: the share of successful GRASPs that lifted an
    already placed object, the put-backs per episode (``episode_facts``), and over all PLACEs the
    median goal distance of the placed object, the share within the completion threshold and the
    share beyond ``NEAR_FACTOR`` times it (far off)."""
    n = len(records)
    done = [r for r in records if r.completed]
    rate = len(done) / n if n else 0.0
    steps = np.array([r.steps for r in done], dtype=float)
    prims = np.array([r.primitives for r in done], dtype=float)
    grasps = sum(r.grasps for r in records)
    after = sum(r.grasps_after_push for r in records)
    successes = sum(r.grasp_successes for r in records)
    place_errors = np.array([e for r in records for e in r.place_errors], dtype=float)
    thresholds = np.array([r.completion_threshold for r in records for _ in r.place_errors], dtype=float)
    counted = [r.put_backs for r in records if r.put_backs is not None]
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
        "place_within_threshold_rate": float(np.mean(place_errors < thresholds)) if len(place_errors) else None,
        "place_far_rate": float(np.mean(place_errors > NEAR_FACTOR * thresholds)) if len(place_errors) else None,
        "put_backs_per_episode": float(np.mean(counted)) if counted else None,
        # the share of PLACEs that took another object's goal, and of those a look-alike's (episode_facts)
        "place_other_goal_rate": _rate(
            sum(r.diagnostics.get("places_at_other_goal", 0) for r in records), len(place_errors)
        ),
        "place_lookalike_goal_rate": _rate(
            sum(r.diagnostics.get("places_at_lookalike_goal") or 0 for r in records), len(place_errors)
        ),
        "out_of_workspace_episodes": sum(r.terminated_reason == "out_of_workspace" for r in records),
        "unreached_motions": sum(r.unreached_motions for r in records),
        # failed episodes that took one action LOOP_REPEATS times in a row or more (stuck in a loop)
        "looping_failures": sum(
            not r.completed and r.diagnostics.get("longest_repeat", 0) >= LOOP_REPEATS for r in records
        ),
        # failed episodes that left an object misplaced which another object looks like (LOOKALIKE_COLOR_DISTANCE)
        # (None where no record knows its objects' colours)
        "lookalike_failures": None
        if all(r.diagnostics.get("lookalike_misplaced") is None for r in records)
        else sum(not r.completed and bool(r.diagnostics.get("lookalike_misplaced")) for r in records),
        # the share of the failed episodes' misplaced objects that another object looks like ...
        "lookalike_misplaced_rate": _rate(
            sum(len(r.diagnostics.get("lookalike_misplaced") or []) for r in records if not r.completed),
            sum(
                len(r.diagnostics.get("misplaced", []))
                for r in records
                if not r.completed and r.diagnostics.get("lookalike_misplaced") is not None
            ),
        ),
        # ... and of all objects: what chance alone would give
        "lookalike_object_rate": _rate(
            sum(r.diagnostics.get("lookalike_objects") or 0 for r in records),
            sum(r.num_objects for r in records if r.diagnostics.get("lookalike_objects") is not None),
        ),
        "failure_causes": count_causes([r.failure_cause for r in records]),
        "mean_wall_time_s": float(np.mean([r.wall_time_s for r in records])) if n else 0.0,
        **({"scenes": _per_scene(records)} if any(r.scene is not None for r in records) else {}),
    }


def _per_scene(records: list[EpisodeRecord]) -> dict:
    """{scene name: episodes, completion rate, mean primitives, failure causes} of scene-file episodes."""
    by_scene: dict[str, list[EpisodeRecord]] = {}
    for record in records:
        by_scene.setdefault(str(record.scene), []).append(record)
    return {
        name: {
            "episodes": len(group),
            "completion_rate": sum(r.completed for r in group) / len(group),
            "mean_primitives": float(np.mean([r.primitives for r in group])),
            "failure_causes": {k: v for k, v in count_causes([r.failure_cause for r in group]).items() if v},
        }
        for name, group in sorted(by_scene.items())
    }
