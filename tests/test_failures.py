"""Failure causes: each cause of the documented list on an episode built for it, their precedence,
and the same records from a plain ``env.rollout`` as from ``run_episode``."""

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from rearrange.envs.actions import Primitive, encode_action
from rearrange.envs.scenarios import MAX_OBJECTS
from rearrange.evaluation import FAILURE_CAUSES, episode_facts, failure_cause, record_from_episode, summarize
from rearrange.evaluation.failures import LOOP_REPEATS, longest_repeat

R, P = 4, 8  # rotations and heightmap side of the actions below (the pixel does not matter here)
THRESHOLD = 0.05
PUSH, GRASP, PLACE = Primitive.PUSH, Primitive.GRASP, Primitive.PLACE
UP = 0.15  # an object held in the gripper is this high


def _pad(rows):
    out = torch.zeros(MAX_OBJECTS, 3)
    out[: len(rows)] = torch.tensor(rows, dtype=torch.float32)
    return out


def episode(goals, positions, steps, completed=False, out_of_workspace=False, colors=None):
    """A [T] episode TensorDict with the env's keys. ``positions``: T + 1 arrangements (before the
    first step, then after each); ``steps``: T (primitive, grasp_success, held object after);
    ``colors``: the objects' RGB (None: the episode has no ``object_colors``)."""
    n = len(goals)
    held = [-1] + [h for _, _, h in steps]
    T = len(steps)
    flags = torch.zeros(T, 1, dtype=torch.bool)
    last = flags.clone()
    last[-1] = True

    def state(i):
        return dict(
            object_positions=_pad(positions[i]),
            goal_positions=_pad(goals),
            object_mask=torch.arange(MAX_OBJECTS) < n,
            held_object=torch.tensor([held[i]]),
            **({} if colors is None else {"object_colors": _pad(colors)}),
        )

    stack = lambda idx: {k: torch.stack([state(i)[k] for i in idx]) for k in state(0)}  # noqa: E731
    nxt = dict(
        stack(range(1, T + 1)),
        grasp_success=torch.tensor([[ok] for _, ok, _ in steps]),
        push_success=flags.clone(),
        motion_unreached=flags.clone(),
        completed=last & completed,
        out_of_workspace=last & out_of_workspace,
        reward=torch.zeros(T, 1),
        done=last.clone(),
        terminated=last & (completed or out_of_workspace),
        truncated=last & (not (completed or out_of_workspace)),
        max_goal_error=torch.zeros(T, 1),
        mean_goal_error=torch.zeros(T, 1),
    )
    return TensorDict(
        dict(stack(range(T)), action=torch.tensor([encode_action(p, 0, 0, 0, R, P, P) for p, _, _ in steps]), next=nxt),
        batch_size=[T],
    )


def cause(ep):
    return failure_cause(episode_facts(ep, (R, P, P), THRESHOLD))


GOALS = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]
AT_GOALS = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]


def test_completed_episode_has_no_cause():
    ep = episode(
        GOALS,
        [[[0.1, 0.1, 0], [0.2, 0, 0]], [[0.0, 0.1, UP], [0.2, 0, 0]], AT_GOALS],
        [(GRASP, True, 0), (PLACE, False, -1)],
        completed=True,
    )
    assert cause(ep) is None


def test_out_of_workspace_comes_first():
    far = [[0.1, 0.1, 0], [0.2, 0, 0]]
    ep = episode(GOALS, [far] * 4, [(GRASP, False, -1)] * 3, out_of_workspace=True)
    assert cause(ep) == "out_of_workspace"  # although its grasps failed too


def test_grasp_failures():
    far = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    assert cause(episode(GOALS, [far] * 4, [(GRASP, False, -1)] * 3)) == "grasp_failures"


def test_blocked_goal():
    # object 0 ends on object 1's goal; object 1 waits beside it
    start = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    end = [[0.21, 0.01, 0], [0.3, 0.1, 0]]
    ep = episode(GOALS, [start, [[0.1, 0.1, UP], [0.3, 0.1, 0]], end], [(GRASP, True, 0), (PLACE, False, -1)])
    assert cause(ep) == "blocked_goal"


def test_regrasp_placed():
    lifted = [[0.0, 0.0, UP], [0.3, 0.1, 0]]
    placed = [[0.0, 0.0, 0], [0.3, 0.1, 0]]
    steps = [(GRASP, True, 0), (PLACE, False, -1)] * 2
    assert cause(episode(GOALS, [placed, lifted, placed, lifted, placed], steps)) == "regrasp_placed"


def test_put_backs_count_the_places_that_left_the_object_where_it_was_lifted():
    before = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    lifted = [[0.5, 0.5, UP], [0.3, 0.1, 0]]  # held at the rest pose, far from where it was lifted
    back = [[0.12, 0.1, 0], [0.3, 0.1, 0]]  # 2 cm from where it was lifted: a put-back
    moved = [[0.05, 0.1, 0], [0.3, 0.1, 0]]  # 7 cm on: not one
    steps = [(GRASP, True, 0), (PLACE, False, -1)] * 2
    facts = episode_facts(episode(GOALS, [before, lifted, back, lifted, moved], steps), (R, P, P), THRESHOLD)
    assert facts["put_backs"] == 1
    records = [
        record_from_episode(
            episode(GOALS, [before, lifted, back, lifted, moved], steps), (R, P, P), THRESHOLD, "general", 0
        ),
        record_from_episode(
            episode(GOALS, [before, lifted, [[0.01, 0.0, 0], [0.3, 0.1, 0]]], steps[:2]),
            (R, P, P),
            THRESHOLD,
            "general",
            1,
        ),
    ]
    assert [r.put_backs for r in records] == [1, 0]
    summary = summarize(records)
    assert summary["put_backs_per_episode"] == 0.5
    # PLACE errors 15.6 cm and 11.2 cm (beyond twice the 5 cm threshold: far off) and 1 cm
    assert summary["place_far_rate"] == pytest.approx(2 / 3)


def test_disturbed_placed():
    placed = [[0.0, 0.0, 0], [0.3, 0.1, 0]]
    knocked = [[0.08, 0.0, 0], [0.3, 0.1, 0]]
    lifted = [[0.08, 0.0, UP], [0.3, 0.1, 0]]
    # a push knocks the placed object off, it is put back, and knocked off again
    steps = [(PUSH, False, -1), (GRASP, True, 0), (PLACE, False, -1), (PUSH, False, -1)]
    assert cause(episode(GOALS, [placed, knocked, lifted, placed, knocked], steps)) == "disturbed_placed"


def test_push_no_progress():
    a = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    b = [[0.12, 0.1, 0], [0.3, 0.1, 0]]  # pushed, but away from its goal
    assert cause(episode(GOALS, [a, b, b, b], [(PUSH, True, -1)] * 3)) == "push_no_progress"


def test_wrong_place():
    start = [[0.1, 0.1, 0], [0.2, 0.0, 0]]
    ep = episode(
        GOALS,
        [start, [[0.1, 0.1, UP], [0.2, 0, 0]], [[-0.15, 0.0, 0], [0.2, 0, 0]]],
        [(GRASP, True, 0), (PLACE, False, -1)],
    )
    assert cause(ep) == "wrong_place"


def test_near_miss():
    start = [[0.1, 0.1, 0], [0.2, 0.0, 0]]
    ep = episode(
        GOALS,
        [start, [[0.1, 0.1, UP], [0.2, 0, 0]], [[0.07, 0.0, 0], [0.2, 0, 0]]],
        [(GRASP, True, 0), (PLACE, False, -1)],
    )
    assert cause(ep) == "near_miss"


def test_never_grasped():
    start = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    ep = episode(
        GOALS,
        [start, [[0.1, 0.1, 0], [0.3, 0.1, UP]], [[0.1, 0.1, 0], [0.2, 0, 0]]],
        [(GRASP, True, 1), (PLACE, False, -1)],
    )
    assert cause(ep) == "never_grasped"


def test_held_at_limit():
    # placed well, then lifted again as the step limit came: the object is in the gripper at the end
    start = [[0.1, 0.1, 0], [0.2, 0.0, 0]]
    lifted = [[0.0, 0.0, UP], [0.2, 0, 0]]
    ep = episode(
        GOALS,
        [start, [[0.1, 0.1, UP], [0.2, 0, 0]], AT_GOALS, lifted],
        [(GRASP, True, 0), (PLACE, False, -1), (GRASP, True, 0)],
    )
    assert cause(ep) == "held_at_limit"


def test_the_catch_all():
    # placed well, then knocked far by a single push: no listed behaviour repeats
    start = [[0.1, 0.1, 0], [0.2, 0.0, 0]]
    ep = episode(
        GOALS,
        [start, [[0.1, 0.1, UP], [0.2, 0, 0]], AT_GOALS, [[0.0, -0.2, 0], [0.2, 0, 0]]],
        [(GRASP, True, 0), (PLACE, False, -1), (PUSH, True, -1)],
    )
    assert cause(ep) == "other"


def test_summary_counts_every_failure_once():
    far = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    episodes = [
        episode(GOALS, [far] * 4, [(GRASP, False, -1)] * 3),
        episode(GOALS, [far] * 4, [(GRASP, False, -1)] * 3, out_of_workspace=True),
    ]
    records = [record_from_episode(ep, (R, P, P), THRESHOLD, "general", seed) for seed, ep in enumerate(episodes)]
    causes = summarize(records)["failure_causes"]
    assert list(causes) == list(FAILURE_CAUSES)
    assert causes["grasp_failures"] == 1 and causes["out_of_workspace"] == 1 and sum(causes.values()) == 2


def test_an_episode_repeating_one_action_counts_as_stuck_in_a_loop():
    assert longest_repeat([3, 3, 1, 3, 3, 3, 2]) == 3 and longest_repeat([]) == 0 and longest_repeat([4]) == 1
    far = [[0.1, 0.1, 0], [0.3, 0.1, 0]]
    loop = [(PUSH, False, -1)] * LOOP_REPEATS  # the same PUSH (the same flat action) again and again
    varied = [(PUSH, False, -1), (GRASP, False, -1)] * LOOP_REPEATS
    episodes = [episode(GOALS, [far] * (len(steps) + 1), steps) for steps in (loop, varied, loop[:-1])]
    records = [record_from_episode(ep, (R, P, P), THRESHOLD, "general", seed) for seed, ep in enumerate(episodes)]
    assert [r.diagnostics["longest_repeat"] for r in records] == [LOOP_REPEATS, 1, LOOP_REPEATS - 1]
    assert summarize(records)["looping_failures"] == 1


@pytest.fixture(scope="module")
def small_env():
    from rearrange.envs import RearrangeEnv

    env = RearrangeEnv(num_objects=2, seed=5, heightmap_pixels=64, num_rotations=4, max_steps=6)
    yield env
    env.close()


def test_a_plain_rollout_gives_the_records_of_run_episode(small_env):
    """env.rollout(policy=OraclePolicy(env)) carries everything a record needs: the same record
    (and summary) as rearrange eval's run_episode on the same seed, from the TensorDict alone."""
    from rearrange.evaluation import run_episode
    from rearrange.policies import OraclePolicy, RandomLegalPolicy

    env = small_env
    for make_policy in (OraclePolicy, lambda e: RandomLegalPolicy(e, seed=3)):
        env.set_seed(40)
        rollout = env.rollout(env.config.step_limit, policy=make_policy(env), break_when_any_done=True)
        from_rollout = record_from_episode(
            rollout, tuple(env.action_shape[1:]), THRESHOLD, "general", 40, robot="panda"
        )
        env.set_seed(40)
        played = run_episode(env, make_policy(env))
        a, b = from_rollout.to_dict(), played.to_dict()
        a.pop("wall_time_s"), b.pop("wall_time_s")
        assert a == b
        assert (played.failure_cause is None) == played.completed
        assert played.failure_cause is None or played.failure_cause in FAILURE_CAUSES
        summary = summarize([from_rollout])
        assert sum(summary["failure_causes"].values()) == (not played.completed)


@pytest.mark.parametrize("experiment", [None, "cpu_recipe.yaml", "levers/learned_place.yaml"])
def test_privileged_keys_are_never_inputs_of_the_policy(experiment):
    """Nor of a trained run's actor, skip rules and shape-aware parts included: simulator object ids
    and positions may label training (hindsight), never reach the policy."""
    from rearrange.envs.torchrl_env import PRIVILEGED_KEYS
    from rearrange.modules import QNetConfig, RearrangeActor, RearrangeQNet, action_spec

    if experiment is None:
        qnet = RearrangeQNet(QNetConfig(backbone="resnet18", num_rotations=4, mode="fast"))
        actor = RearrangeActor(qnet, action_spec(4, 64, 64))
    else:
        from rearrange.training.config import load_config
        from rearrange.training.trainer import build_actor, build_qnet

        cfg = load_config(Path(__file__).parents[1] / "experiments" / experiment)
        qnet = build_qnet(cfg.model, torch.device("cpu"))
        actor = build_actor(cfg, qnet, torch.device("cpu"))
    for module in (qnet, actor):
        inputs = {k if isinstance(k, str) else k[-1] for k in module.in_keys}
        assert inputs and not inputs & set(PRIVILEGED_KEYS), inputs & set(PRIVILEGED_KEYS)


def test_lookalikes_are_objects_with_another_colour_within_the_distance():
    from rearrange.evaluation.failures import LOOKALIKE_COLOR_DISTANCE, lookalikes

    red, near_red, blue = (0.9, 0.1, 0.1), (0.9 - LOOKALIKE_COLOR_DISTANCE / 2, 0.1, 0.1), (0.1, 0.1, 0.9)
    assert lookalikes([red, near_red, blue]) == [True, True, False]
    assert lookalikes([red, (0.9 - 2 * LOOKALIKE_COLOR_DISTANCE, 0.1, 0.1)]) == [False, False]
    assert lookalikes([red]) == [False]


def test_failed_episodes_name_their_misplaced_lookalikes():
    """Object 1 is misplaced in both episodes; in the first it looks like object 0, in the second not."""
    misplaced = [[0.0, 0.0, 0.0], [0.3, 0.1, 0.0]]
    steps = [(PUSH, False, -1)]
    red, near_red, blue = (0.9, 0.1, 0.1), (0.8, 0.15, 0.1), (0.1, 0.1, 0.9)
    records = [
        record_from_episode(episode(GOALS, [misplaced] * 2, steps, colors=c), (R, P, P), THRESHOLD, "general", 0)
        for c in ([red, near_red], [red, blue])
    ]
    assert [r.diagnostics["lookalike_misplaced"] for r in records] == [[1], []]
    assert summarize(records)["lookalike_failures"] == 1
    assert [r.diagnostics["lookalike_objects"] for r in records] == [2, 0]
    assert summarize(records)["lookalike_object_rate"] == 0.5  # 2 of the 4 objects
    assert summarize(records)["lookalike_misplaced_rate"] == 0.5  # object 1 of the first, not of the second
    done = episode(GOALS, [AT_GOALS] * 2, steps, completed=True, colors=[red, near_red])
    record = record_from_episode(done, (R, P, P), THRESHOLD, "general", 2)
    assert record.diagnostics["lookalike_misplaced"] == [] and summarize([record])["lookalike_failures"] == 0
    no_colors = record_from_episode(episode(GOALS, [misplaced] * 2, steps), (R, P, P), THRESHOLD, "general", 3)
    assert no_colors.diagnostics["lookalike_misplaced"] is None and summarize([no_colors])["lookalike_failures"] is None


def test_places_at_another_objects_goal_are_counted_and_named_lookalike_or_not():
    """Object 0 is grasped and placed on object 1's goal (0.2, 0); the same PLACE on its own goal
    counts nothing, and only a look-alike object 1 makes it a look-alike's goal."""
    start = [[0.1, 0.1, 0.0], [0.3, 0.1, 0.0]]
    lifted = [[0.1, 0.1, UP], [0.3, 0.1, 0.0]]
    steps = [(GRASP, True, 0), (PLACE, False, -1)]
    red, near_red, blue = (0.9, 0.1, 0.1), (0.8, 0.15, 0.1), (0.1, 0.1, 0.9)

    def facts(landing, colors):
        ep = episode(GOALS, [start, lifted, [landing, start[1]]], steps, colors=colors)
        return episode_facts(ep, (R, P, P), THRESHOLD)

    on_other = facts([0.21, 0.01, 0.0], [red, near_red])
    assert (on_other["places_at_other_goal"], on_other["places_at_lookalike_goal"]) == (1, 1)
    unlike = facts([0.21, 0.01, 0.0], [red, blue])
    assert (unlike["places_at_other_goal"], unlike["places_at_lookalike_goal"]) == (1, 0)
    own = facts([0.01, 0.01, 0.0], [red, near_red])
    assert (own["places_at_other_goal"], own["places_at_lookalike_goal"]) == (0, 0)
    no_colors = facts([0.21, 0.01, 0.0], None)
    assert (no_colors["places_at_other_goal"], no_colors["places_at_lookalike_goal"]) == (1, None)
    record = record_from_episode(
        episode(GOALS, [start, lifted, [[0.21, 0.01, 0.0], start[1]]], steps, colors=[red, near_red]),
        (R, P, P),
        THRESHOLD,
        "general",
        0,
    )
    summary = summarize([record])
    assert summary["place_other_goal_rate"] == 1.0 and summary["place_lookalike_goal_rate"] == 1.0
