"""Why an episode failed: one cause per failed episode, from the simulator's privileged state.

The cause is decided from an episode's TensorDict alone (a rollout, ``[T]`` steps, as
``env.rollout`` or ``run_episode`` produce it): the action of every step, its ``next`` outcome
keys, and the privileged keys ``object_positions``, ``goal_positions``, ``object_mask`` and
``held_object`` (``rearrange.envs.torchrl_env.PRIVILEGED_KEYS``), which the policy never sees.

Beside the cause, ``episode_facts`` reports ``put_backs``, the PLACEs that left the held object
within ``PUT_BACK_RADIUS`` (x, y) of where it lay before the GRASP that lifted it (a pick-and-place
that moved nothing), and ``longest_repeat``, the most times one action was taken in a row: an
episode that ends repeating an action (``LOOP_REPEATS`` times or more) is stuck in a loop whatever
its cause, since the simulation is deterministic and a greedy policy that sees the
same scene takes the same action (``policy.skips.tried_radius`` breaks such loops).

Beside them too, ``lookalike_misplaced``: the misplaced objects that another object of the episode
looks like (``lookalikes``: colours within ``LOOKALIKE_COLOR_DISTANCE``, from the privileged
``object_colors``). It is not a cause (it says what was confused, not what the policy did), but
the failures it marks are many more than chance gives: the evaluation reports it beside the share
of all objects that have a look-alike. ``places_at_other_goal`` counts the PLACEs that left the held
object off its own goal and within the completion threshold (x, y) of another object's goal, and
``places_at_lookalike_goal`` those of them where that other object looks like the held one: what a
template match that cannot tell the two apart does.

``FAILURE_CAUSES`` lists the causes in their order of precedence: a failed episode gets the first
one whose condition holds, so each failure gets exactly one. "Placed" means within the completion
threshold of its goal; "misplaced", beyond it.

| cause | condition |
|---|---|
| ``worker_died`` | the episode was never played to its end: the simulator process playing it died twice (``rearrange.evaluation.parallel``; not a policy failure) |
| ``out_of_workspace`` | an object left the workspace (fell off the table, or was pushed out of view): the env ended the episode |
| ``grasp_failures`` | at least ``MIN_REPEATS`` GRASPs failed, and at least half of all GRASPs |
| ``blocked_goal`` | at the end, a misplaced object's goal is still covered by another object (centres within ``BLOCK_RADIUS`` in x, y): the blocker was never cleared away, as a swap needs |
| ``regrasp_placed`` | at least ``MIN_REPEATS`` successful GRASPs lifted an object that was already placed |
| ``disturbed_placed`` | at least ``MIN_REPEATS`` times a primitive moved an object other than the one it handled off its goal (e.g. pushes knocking placed objects away) |
| ``push_no_progress`` | at least ``MIN_REPEATS`` PUSHes, making up at least a third of the primitives, and the pushes together brought the objects no closer to their goals |
| ``wrong_place`` | a misplaced object's last PLACE put it more than twice the threshold from its goal |
| ``near_miss`` | every misplaced object is within twice the threshold of its goal (placed imprecisely) |
| ``never_grasped`` | a misplaced object was never lifted in the whole episode |
| ``held_at_limit`` | the step limit came while an object was in the gripper: its PLACE never happened |
| ``other`` | none of the above (the catch-all) |
"""

from __future__ import annotations

import math
from collections import Counter

import torch
from tensordict import TensorDictBase

from rearrange.envs.actions import Primitive, decode_action
from rearrange.envs.torchrl_env import PUT_BACK_RADIUS

FAILURE_CAUSES = (
    "worker_died",
    "out_of_workspace",
    "grasp_failures",
    "blocked_goal",
    "regrasp_placed",
    "disturbed_placed",
    "push_no_progress",
    "wrong_place",
    "near_miss",
    "never_grasped",
    "held_at_limit",
    "other",
)
BLOCK_RADIUS = 0.03  # m: another object's centre this close (in x, y) to a goal covers it
MIN_REPEATS = 2  # a behaviour counts as the cause when it happened at least this often
PUSH_SHARE = 1 / 3  # ... and, for pushes, made up at least this share of the primitives
NEAR_FACTOR = 2.0  # "near": within this many completion thresholds
LOOP_REPEATS = 5  # one action taken this many times in a row: the episode is stuck in a loop
# two objects whose RGB colours (in [0, 1]) are closer than this look alike to features that pool
# colour and height over cells (Eq. 3 and Eq. 4 on the pooled heightmaps), whatever their outlines
LOOKALIKE_COLOR_DISTANCE = 0.25


def looks_alike(a, b) -> bool:
    """Whether two RGB colours in [0, 1] are within ``LOOKALIKE_COLOR_DISTANCE`` (Euclidean)."""
    return math.dist(a, b) < LOOKALIKE_COLOR_DISTANCE


def lookalikes(colors) -> list[bool]:
    """For each object, whether another object of the episode looks like it: [N] RGB colours in
    [0, 1] -> [N] bools (``looks_alike`` another colour)."""
    return [any(j != i and looks_alike(a, b) for j, b in enumerate(colors)) for i, a in enumerate(colors)]


def longest_repeat(actions: list[int]) -> int:
    """The most times one flat action occurs in a row in ``actions`` (0 for none)."""
    best = run = 0
    for i, action in enumerate(actions):
        run = run + 1 if i and action == actions[i - 1] else 1
        best = max(best, run)
    return best


def _goals_taken(goals: torch.Tensor, position: torch.Tensor, held: int, threshold: float) -> list[int]:
    """The other objects whose goals a PLACE of object ``held`` at ``position`` took (x, y within
    ``threshold``): which ones, to tell look-alikes."""
    near = (goals[:, :2] - position[:2]).norm(dim=-1) < threshold
    return [j for j in near.nonzero().flatten().tolist() if j != held]


def _goal_blocked(final: torch.Tensor, goals: torch.Tensor, i: int) -> bool:
    """Another object lies within ``BLOCK_RADIUS`` of object ``i``'s goal at the end."""
    others = [j for j in range(len(goals)) if j != i]
    return bool(others) and bool(((final[others, :2] - goals[i, :2]).norm(dim=-1) < BLOCK_RADIUS).any())


def episode_facts(episode: TensorDictBase, action_shape: tuple[int, int, int], threshold: float) -> dict:
    """Counts and per-object facts of one episode, from its ``[T]`` TensorDict.

    ``action_shape`` is (rotations, rows, cols) of the flat action; ``threshold`` the completion
    threshold (m). Returns plain Python numbers and lists (JSON-ready)."""
    mask = episode[0]["object_mask"].bool()
    goals = episode[0]["goal_positions"][mask].double()
    colors = episode[0]["object_colors"][mask].tolist() if "object_colors" in episode.keys() else None
    alike = None if colors is None else lookalikes(colors)
    before_all = episode["object_positions"][:, mask].double()  # [T, N, 3] before each step
    after_all = episode["next", "object_positions"][:, mask].double()  # [T, N, 3] after each step
    primitives = [int(decode_action(int(a), *action_shape).primitive) for a in episode["action"]]
    grasp_success = episode["next", "grasp_success"].reshape(-1).tolist()
    held_before = episode["held_object"].reshape(-1).tolist()
    held_after = episode["next", "held_object"].reshape(-1).tolist()
    distances_before, distances_after = (before_all - goals).norm(dim=-1), (after_all - goals).norm(dim=-1)  # [T, N]
    n = len(goals)
    failed_grasps = placed_regrasps = disturbed = put_backs = at_other_goal = at_lookalike_goal = 0
    lifted_from: dict[int, torch.Tensor] = {}  # where each held object lay before its GRASP
    push_progress, lifted, place_errors = 0.0, [False] * n, []
    last_place_error: list[float | None] = [None] * n
    for t, primitive in enumerate(primitives):
        d_before, d_after = distances_before[t], distances_after[t]
        handled = held_before[t] if primitive == Primitive.PLACE else held_after[t]
        if primitive == Primitive.GRASP:
            if grasp_success[t] and held_after[t] >= 0:
                lifted[held_after[t]] = True
                lifted_from[held_after[t]] = before_all[t][held_after[t]]
                placed_regrasps += int(d_before[held_after[t]] < threshold)
            elif not grasp_success[t]:
                failed_grasps += 1
        elif primitive == Primitive.PLACE and held_before[t] >= 0:
            held = held_before[t]
            error = float(d_after[held])
            last_place_error[held] = error
            place_errors.append(error)
            taken = [] if error < threshold else _goals_taken(goals, after_all[t][held], held, threshold)
            at_other_goal += int(bool(taken))
            at_lookalike_goal += int(colors is not None and any(looks_alike(colors[held], colors[j]) for j in taken))
            origin = lifted_from.pop(held, None)
            if origin is not None:
                put_backs += int((after_all[t][held, :2] - origin[:2]).norm() < PUT_BACK_RADIUS)
        elif primitive == Primitive.PUSH:
            push_progress += float(d_before.sum() - d_after.sum())
        knocked = (d_before < threshold) & (d_after >= threshold)
        if 0 <= handled < n:
            knocked[handled] = False
        disturbed += int(knocked.any())

    final, d_final = after_all[-1], distances_after[-1]
    misplaced = [i for i in range(n) if d_final[i] >= threshold]
    blocked = [i for i in misplaced if _goal_blocked(final, goals, i)]
    last = episode[-1]["next"]
    return dict(
        primitives=len(primitives),
        longest_repeat=longest_repeat(episode["action"].reshape(-1).tolist()),
        pushes=primitives.count(Primitive.PUSH),
        grasps=primitives.count(Primitive.GRASP),
        failed_grasps=failed_grasps,
        placed_regrasps=placed_regrasps,
        put_backs=put_backs,
        places_at_other_goal=at_other_goal,
        # ... of them, those where that other object looks like the held one (None: no object_colors)
        places_at_lookalike_goal=None if colors is None else at_lookalike_goal,
        disturbed_placed=disturbed,
        push_progress_m=push_progress,
        misplaced=misplaced,
        blocked_goals=blocked,
        never_lifted=[i for i in misplaced if not lifted[i]],
        # misplaced objects that another object looks like (None: the episode has no object_colors)
        lookalike_misplaced=None if alike is None else [i for i in misplaced if alike[i]],
        lookalike_objects=None if alike is None else sum(alike),  # misplaced or not
        final_distances=[float(v) for v in d_final],
        last_place_errors=last_place_error,
        place_errors=place_errors,
        held_at_end=int(last["held_object"].item()) >= 0,
        completed=bool(last["completed"].item()),
        out_of_workspace=bool(last["out_of_workspace"].item()),
        threshold=threshold,
    )


def failure_cause(facts: dict) -> str | None:
    """The first cause of ``FAILURE_CAUSES`` whose condition holds (None for a completed episode)."""
    if facts["completed"]:
        return None
    threshold = facts["threshold"]
    if facts["out_of_workspace"]:
        return "out_of_workspace"
    if facts["failed_grasps"] >= MIN_REPEATS and 2 * facts["failed_grasps"] >= facts["grasps"]:
        return "grasp_failures"
    if facts["blocked_goals"]:
        return "blocked_goal"
    if facts["placed_regrasps"] >= MIN_REPEATS:
        return "regrasp_placed"
    if facts["disturbed_placed"] >= MIN_REPEATS:
        return "disturbed_placed"
    if (
        facts["pushes"] >= MIN_REPEATS
        and facts["pushes"] >= PUSH_SHARE * facts["primitives"]
        and facts["push_progress_m"] <= 0.0
    ):
        return "push_no_progress"
    misplaced = facts["misplaced"]
    errors = [facts["last_place_errors"][i] for i in misplaced]
    if any(e is not None and e > NEAR_FACTOR * threshold for e in errors):
        return "wrong_place"
    if misplaced and all(facts["final_distances"][i] < NEAR_FACTOR * threshold for i in misplaced):
        return "near_miss"
    if facts["never_lifted"]:
        return "never_grasped"
    if facts["held_at_end"]:
        return "held_at_limit"
    return "other"


def count_causes(causes: list[str | None]) -> dict[str, int]:
    """{cause: count} over the failed episodes, every cause of ``FAILURE_CAUSES`` listed (in order)."""
    counts = Counter(c for c in causes if c is not None)
    unknown = set(counts) - set(FAILURE_CAUSES)
    if unknown:
        raise ValueError(f"unknown failure cause(s) {sorted(unknown)}: allowed {list(FAILURE_CAUSES)}")
    return {cause: counts.get(cause, 0) for cause in FAILURE_CAUSES}
