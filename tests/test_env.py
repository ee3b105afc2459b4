"""The TorchRL env over the ManiSkill3 task, with real physics and rendering (CPU)."""

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector  # torchrl 0.15 renamed SyncDataCollector to Collector
from torchrl.envs.utils import check_env_specs

from rearrange.envs import RearrangeEnv
from rearrange.envs.actions import Primitive, decode_action, encode_action
from rearrange.envs.primitives import PUSH_BACKOFF, PUSH_SUPPORT_RADIUS
from rearrange.envs.rewards import RewardConfig
from rearrange.envs.torchrl_env import TRIED_HISTORY
from rearrange.envs.workspace import world_to_pixel
from rearrange.modules import RearrangeActor
from rearrange.policies import OraclePolicy, RandomLegalPolicy

KEYS = (
    "color_heightmap",
    "depth_heightmap",
    "goal_color_heightmap",
    "goal_depth_heightmap",
    "grasp_color_heightmap",
    "grasp_depth_heightmap",
    "grasp_pixel",
    "holding",
    "primitive_mask",
)


@pytest.fixture(scope="module")
def env():
    e = RearrangeEnv(num_objects=3, seed=11)
    yield e
    e.close()


def _snapshot(env):
    return (
        env.task.object_positions().copy(),
        env.task.agent.robot.get_qpos().clone(),
        {k: v.copy() for k, v in env._obs.items()},
        env.steps,
    )


def _empty_pixel(td):
    depth = td["depth_heightmap"][0].numpy()
    free = np.argwhere(depth == 0)
    # a free pixel far from every object, away from the edges
    best = max(free[::97], key=lambda rc: min(np.hypot(*(np.argwhere(depth > 0) - rc).T)) if (depth > 0).any() else 0)
    return int(best[0]), int(best[1])


def test_check_env_specs(env):
    check_env_specs(env, seed=3)


def test_reset_renders_goal_and_current_scene_without_robot(env):
    td = env.reset()
    for key in KEYS:
        assert key in td.keys()
    assert td["color_heightmap"].shape == (3, 224, 224) and td["depth_heightmap"].shape == (1, 224, 224)
    assert td["primitive_mask"].tolist() == [True, True, False] and not td["holding"].item()
    goal_depth, depth = td["goal_depth_heightmap"][0].numpy(), td["depth_heightmap"][0].numpy()
    for goal, pos in zip(env.task.goal_positions, env.task.object_positions()):
        gr, gc = world_to_pixel(goal[0], goal[1], env.workspace)
        r, c = world_to_pixel(pos[0], pos[1], env.workspace)
        assert goal_depth[gr, gc] > 0.01 and depth[r, c] > 0.01
    # nothing in view is taller than the tallest object: the robot is out of the camera's view
    assert depth.max() < 0.07 and goal_depth.max() < 0.07
    assert torch.all(td["grasp_depth_heightmap"] == 0)


def test_scenarios_are_reproducible():
    a, b = RearrangeEnv(num_objects=2, seed=5), RearrangeEnv(num_objects=2, seed=5)
    ta, tb = a.reset(), b.reset()
    np.testing.assert_allclose(a.task.goal_positions, b.task.goal_positions, atol=1e-6)
    assert torch.allclose(ta["depth_heightmap"], tb["depth_heightmap"], atol=1e-6)
    a.set_seed(5)
    ta2 = a.reset()
    assert torch.allclose(ta["goal_depth_heightmap"], ta2["goal_depth_heightmap"], atol=1e-6)
    a.close(), b.close()


def test_initial_arrangement_has_no_interpenetration(env):
    """Objects laid out by the scenario barely move when physics settles them (interpenetrating
    bodies would be pushed apart)."""
    for _ in range(3):
        env.reset()
        laid = env.scenario.initial_poses[:, :2]
        settled = env.task.object_positions()[:, :2]
        assert np.max(np.linalg.norm(laid - settled, axis=1)) < 0.003


@pytest.mark.parametrize(
    "make_action,match",
    [
        (lambda env: torch.tensor(3 * 16 * 224 * 224), "out of range"),
        (lambda env: torch.tensor(-1), "out of range"),
        (lambda env: torch.tensor(1.0), "dtype torch.float32"),
        (
            lambda env: torch.tensor(encode_action(Primitive.PLACE, 0, 100, 100)),
            "PLACE, which is illegal while nothing is held",
        ),
    ],
)
def test_bad_actions_raise_and_leave_the_simulation_untouched(env, make_action, match):
    td = env.reset()
    before = _snapshot(env)
    with pytest.raises(ValueError, match=match):
        env.step(td.set("action", make_action(env)))
    after = _snapshot(env)
    np.testing.assert_array_equal(before[0], after[0])
    assert torch.equal(before[1], after[1])
    for key in before[2]:
        np.testing.assert_array_equal(before[2][key], after[2][key])
    assert before[3] == after[3]


def test_grasp_on_empty_table_fails(env):
    td = env.reset()
    row, col = _empty_pixel(td)
    out = env.step(td.set("action", torch.tensor(encode_action(Primitive.GRASP, 3, row, col))))["next"]
    assert not out["grasp_success"].item() and out["reward"].item() == 0.0
    assert not out["holding"].item() and out["primitive_mask"].tolist() == [True, True, False]


def test_grasp_on_object_succeeds_then_place_reward_and_masks(env):
    td = env.reset()
    policy = OraclePolicy(env)
    td = policy(td)
    assert decode_action(int(td["action"])).primitive == Primitive.GRASP
    out = env.step(td)["next"]
    assert out["grasp_success"].item() and out["reward"].item() == 1.0
    assert out["holding"].item() and out["primitive_mask"].tolist() == [False, False, True]
    assert out["grasp_pixel"].tolist() == list(decode_action(int(td["action"])))[1:]
    assert torch.equal(out["grasp_depth_heightmap"], td["depth_heightmap"])  # the pre-grasp observation
    # while holding, PUSH and GRASP are illegal
    with pytest.raises(ValueError, match="GRASP, which is illegal while an object is held"):
        env.step(out.clone().set("action", torch.tensor(encode_action(Primitive.GRASP, 0, 10, 10))))
    held = env.held_object
    before = env.goal_distances()
    out = env.step(policy(out))["next"]
    distance = env.goal_distances()
    assert distance[held] < 0.02 < before[held] or before[held] < 0.02
    assert out["reward"].item() > 0  # Eq. 1: closer to the goal is positive
    assert not out["holding"].item() and torch.all(out["grasp_depth_heightmap"] == 0)


def test_grasping_an_object_already_at_its_goal_earns_grasp_placed():
    env = RearrangeEnv(num_objects=3, seed=11, rewards=RewardConfig(grasp_placed=0.25))
    try:
        policy = OraclePolicy(env)
        out = env.step(policy(env.reset()))["next"]  # the oracle grasps a misplaced object
        assert out["grasp_success"].item() and out["reward"].item() == 1.0 and not env.grasped_placed_object
        held = env.held_object
        out = env.step(policy(out))["next"]  # ... and places it at its goal
        assert env.goal_distances()[held] < env.config.rewards.completion_threshold
        again = policy.grasp_action(held, out["depth_heightmap"][0].numpy())
        out = env.step(out.set("action", torch.tensor(again)))["next"]
        assert out["grasp_success"].item() and env.held_object == held
        assert out["reward"].item() == 0.25 and env.grasped_placed_object
        # put back at its goal, the scene looks as it did before that GRASP: the GRASP is a tried action
        assert again not in out["tried_actions"].tolist()
        out = env.step(policy(out))["next"]
        assert env.goal_distances()[held] < env.config.rewards.completion_threshold
        assert again in out["tried_actions"].tolist()
        # a restored episode keeps what was tried where: an empty PUSH after the restore leaves the
        # scene as it was before that GRASP, so both are tried actions of it
        restored = env.restore_episode(env.save_episode())
        row, col = _empty_pixel(restored)
        push = encode_action(Primitive.PUSH, 0, row, col)
        out = env.step(restored.set("action", torch.tensor(push)))["next"]
        assert {again, push} <= set(out["tried_actions"].tolist())
    finally:
        env.close()


@pytest.mark.parametrize("tried_put_backs", [False, True])
def test_a_put_back_object_is_marked_while_its_surroundings_stay(tried_put_backs):
    """Re-grasped at its goal and put down 2 cm from where it was grasped (a put-back), the object
    moved enough that the whole scene no longer looks the same; with ``tried_put_backs`` its footprint
    (and not the other objects) is on ``put_back_mask``, and a skipping actor grasps elsewhere, until the
    object is moved away."""
    env = RearrangeEnv(num_objects=3, seed=11, tried_put_backs=tried_put_backs)
    try:
        policy = OraclePolicy(env)
        out = env.step(policy(env.reset()))["next"]
        held = env.held_object
        out = env.step(policy(out))["next"]  # at its goal
        assert not out["put_back_mask"].any()
        again = policy.grasp_action(held, out["depth_heightmap"][0].numpy())
        out = env.step(out.set("action", torch.tensor(again)))["next"]
        _, rotations, height, width = env.action_shape
        _, _, row, col = decode_action(again, rotations, height, width)
        shift = int(round(0.02 / env.workspace.resolution))
        put_back = encode_action(Primitive.PLACE, 0, row + shift, col, rotations, height, width)
        out = env.step(out.set("action", torch.tensor(put_back)))["next"]
        assert out["put_back_mask"].shape == (1, height, width)

        def marked(i, mask):
            r, c = (int(v) for v in world_to_pixel(*env.task.object_positions()[i, :2], env.workspace))
            return bool(mask[0, r, c])

        mask = out["put_back_mask"]
        others = [i for i in range(env.config.num_objects) if i != held]
        assert marked(held, mask) is tried_put_backs
        assert not any(marked(i, mask) for i in others)
        if not tried_put_backs:
            assert not mask.any()
            return
        # about the object's footprint: more than a disc of 1 cm, less than a disc of 8 cm
        area = float(mask.sum()) * env.workspace.resolution**2
        assert np.pi * 0.01**2 < area < np.pi * 0.08**2
        # a skipping actor whose best GRASP is on the object grasps the next best, off the mask
        q = torch.zeros(env.action_shape)
        q[Primitive.GRASP, :, row, col] = 2.0
        q[Primitive.GRASP, 0] += torch.rand(height, width, generator=torch.Generator().manual_seed(0))
        net = TensorDictModule(
            lambda color, q=q: q.expand(*color.shape[:-3], *q.shape), ["color_heightmap"], ["action_value"]
        )
        for skip, on_mask in ((None, True), (2.0, False)):
            actor = RearrangeActor(net, env.action_spec, rotations, skip_tried_radius=skip)
            chosen = decode_action(int(actor(out.clone())["action"]), rotations, height, width)
            assert chosen.primitive == Primitive.GRASP and bool(mask[0, chosen.row, chosen.col]) is on_mask
        # a restored episode keeps its put-backs; a PUSH through empty table leaves them marked
        restored = env.restore_episode(env.save_episode())
        assert torch.equal(restored["put_back_mask"], mask)
        empty_row, empty_col = _empty_pixel(restored)
        push = encode_action(Primitive.PUSH, 0, empty_row, empty_col, rotations, height, width)
        out = env.step(restored.set("action", torch.tensor(push)))["next"]
        assert torch.equal(out["put_back_mask"], mask)
        # grasped there once more and carried 12 cm away: the surroundings changed
        out = env.step(out.set("action", torch.tensor(again)))["next"]
        assert out["holding"].item() and not out["put_back_mask"].any()  # nothing to grasp while holding
        away = encode_action(
            Primitive.PLACE,
            0,
            row,
            min(col + int(0.12 / env.workspace.resolution), width - 1),
            rotations,
            height,
            width,
        )
        out = env.step(out.set("action", torch.tensor(away)))["next"]
        assert not out["put_back_mask"].any()
    finally:
        env.close()


def test_push_success_signal_both_ways(env):
    td = env.reset()
    row, col = _empty_pixel(td)
    empty_push = encode_action(Primitive.PUSH, 0, row, col)
    out = env.step(td.set("action", torch.tensor(empty_push)))["next"]
    assert not out["push_success"].item() and out["reward"].item() == 0.0
    assert out["tried_actions"].tolist() == [empty_push] + [-1] * (TRIED_HISTORY - 1)  # it changed nothing
    # push an object through its centre, from free table behind it (beyond the radius within which
    # the env lifts a push over what it finds), whichever episode the module's env is on
    depth = out["depth_heightmap"].numpy()
    choices = [(i, action) for i in range(env.config.num_objects) if (action := _push_through(env, i, depth))]
    assert choices, "no object with free table behind it in this scene"
    i, action = choices[0]
    before = env.task.object_positions()[i].copy()
    out = env.step(out.set("action", torch.tensor(action)))["next"]
    moved = np.linalg.norm(env.task.object_positions()[i][:2] - before[:2])
    assert moved > 0.02
    assert out["push_success"].item() and out["reward"].item() == 0.5
    assert (out["tried_actions"] == -1).all()  # the scene changed: nothing is known to change nothing


def test_an_actor_skipping_tried_actions_does_not_repeat_a_push_that_changed_nothing(env):
    """With Q maps that do not change with the scene, a greedy actor repeats an empty PUSH forever;
    with skip_tried_radius it takes the best action outside the skipped disc instead."""
    radius = 3
    for skip, second_is_first in ((None, True), (radius, False)):
        td = env.reset()
        row, col = _empty_pixel(td)
        q = torch.zeros(env.action_shape)
        rows, cols = torch.meshgrid(*(torch.arange(n, dtype=torch.float32) for n in q.shape[-2:]), indexing="ij")
        # the best action: a push through empty table, and next to it the next best
        q[Primitive.PUSH, 0] = 1.0 - ((rows - row) ** 2 + (cols - col) ** 2).sqrt() / 1e3
        net = TensorDictModule(
            lambda color, q=q: q.expand(*color.shape[:-3], *q.shape), ["color_heightmap"], ["action_value"]
        )
        actor = RearrangeActor(net, env.action_spec, env.config.num_rotations, skip_tried_radius=skip)
        first = actor(td)
        assert int(first["action"]) == encode_action(Primitive.PUSH, 0, row, col)
        out = env.step(first)["next"]
        second = int(actor(out)["action"])
        assert (second == int(first["action"])) is second_is_first
        if skip is not None:  # the best outside the disc of the same primitive and rotation
            primitive, rotation, r, c = decode_action(second)
            assert (primitive, rotation) == (Primitive.PUSH, 0)
            assert radius**2 < (r - row) ** 2 + (c - col) ** 2 <= (radius + 1) ** 2


def _push_through(env, i, depth):
    """A PUSH action through object i's centre from free table behind it, or None."""
    positions, spec = env.task.object_positions(), env.scenario.objects[i]
    rotations = env.config.num_rotations
    for k in range(0, rotations, rotations // 4):
        d = np.array([np.cos(2 * np.pi * k / rotations), np.sin(2 * np.pi * k / rotations)])
        start = positions[i, :2] - (spec.footprint_radius + PUSH_SUPPORT_RADIUS + 0.005) * d
        if env.workspace.contains(*start) and env.max_height_near(depth, start, PUSH_SUPPORT_RADIUS) < 0.004:
            r, c = world_to_pixel(*(start + PUSH_BACKOFF * d), env.workspace)
            return encode_action(Primitive.PUSH, k, int(r), int(c), *env.action_shape[1:])
    return None


def test_a_push_that_knocks_a_placed_object_off_its_goal_earns_push_harmful():
    threshold = 0.03
    env = RearrangeEnv(num_objects=3, seed=11, rewards=RewardConfig(push_harmful=-0.25, completion_threshold=threshold))
    try:
        policy = OraclePolicy(env)
        out = env.step(policy(env.reset()))["next"]  # the oracle grasps a misplaced object
        held = env.held_object
        out = env.step(policy(out))["next"]  # ... and places it at its goal
        assert env.goal_distances()[held] < threshold
        action = _push_through(env, held, out["depth_heightmap"].numpy())
        assert action is not None
        out = env.step(out.set("action", torch.tensor(action)))["next"]
        assert env.goal_distances()[held] >= threshold and out["push_success"].item()
        assert out["reward"].item() == -0.25
    finally:
        env.close()


def test_push_singulated_needs_a_moved_object_that_was_in_clutter_and_got_farther():
    from rearrange.envs.rewards import push_singulated

    pair = np.array([[0.0, 0.0, 0.02], [0.05, 0.0, 0.02], [0.20, 0.20, 0.02]])
    apart = pair.copy()
    apart[1, 1] = 0.06  # object 1 pushed sideways: its gap to object 0 grows from 5 to ~7.8 cm
    assert push_singulated(pair, apart, clutter_radius=0.08)
    assert not push_singulated(pair, pair, clutter_radius=0.08)  # nothing moved
    far = pair.copy()
    far[2, 0] = 0.30  # the isolated object moved: it had no neighbour within 8 cm
    assert not push_singulated(pair, far, clutter_radius=0.08)
    closer = pair.copy()
    closer[1, 0] = 0.035  # moved, but towards its neighbour
    assert not push_singulated(pair, closer, clutter_radius=0.08)
    assert push_singulated(pair, apart, clutter_radius=0.08) and not push_singulated(pair, apart, clutter_radius=0.04)
    assert not push_singulated(pair[:1], apart[:1], clutter_radius=0.08)  # one object: no clutter


def test_push_idle_pays_a_push_that_singulates_nothing_less_than_one_that_does():
    """push_idle: an isolated object pushed earns push_idle; an object pushed out of a pair, push_success."""
    rewards = RewardConfig(push_idle=-0.1)
    env = RearrangeEnv(num_objects=3, seed=11, rewards=rewards)
    try:
        td = env.reset()
        radii = [o.footprint_radius for o in env.scenario.objects]
        poses = env.scenario.initial_poses.copy()
        gap = radii[0] + radii[1] + 0.01
        assert gap < rewards.clutter_radius
        poses[:, :2] = [(-0.05, 0.0), (-0.05 + gap, 0.0), (0.12, 0.12)]  # a pair, and one alone
        env.task.set_object_poses(poses)
        env.task.settle()
        row, col = _empty_pixel({"depth_heightmap": torch.as_tensor(env.task.heightmaps()[1])})
        # a push into free space, so that the env's observation shows the objects where they now are
        out = env.step(td.set("action", torch.tensor(encode_action(Primitive.PUSH, 0, row, col))))["next"]

        action = _push_through(env, 2, out["depth_heightmap"].numpy())
        assert action is not None
        out = env.step(out.set("action", torch.tensor(action)))["next"]
        assert out["push_success"].item() and out["reward"].item() == pytest.approx(-0.1)

        positions = env.task.object_positions()
        gap_before = np.linalg.norm(positions[1, :2] - positions[0, :2])
        action = _push_through(env, 1, out["depth_heightmap"].numpy())
        assert action is not None and decode_action(action, *env.action_shape[1:]).rotation != 0  # not into 0
        out = env.step(out.set("action", torch.tensor(action)))["next"]
        positions = env.task.object_positions()
        assert np.linalg.norm(positions[1, :2] - positions[0, :2]) > gap_before + 0.01
        assert out["push_success"].item() and out["reward"].item() == rewards.push_success
    finally:
        env.close()


def test_object_leaving_the_table_terminates_without_exception(env):
    td = env.reset()
    poses = env.scenario.initial_poses.copy()
    poses[0, :2] = (0.6, 0.0)  # test setup: put object 0 beyond the workspace edge, on the table
    env.task.set_object_poses(poses)
    row, col = _empty_pixel(td)
    out = env.step(td.set("action", torch.tensor(encode_action(Primitive.PUSH, 0, row, col))))["next"]
    assert out["out_of_workspace"].item() and out["terminated"].item() and out["done"].item()
    assert not out["completed"].item()


def test_the_task_decides_completion_and_an_object_in_the_gripper_is_not_done(env):
    env.reset()
    env.task.set_object_poses(env.scenario.goal_poses)  # test setup: every object at its goal
    assert env.task.evaluate()["success"].item()
    assert not env.task.evaluate(holding=True)["success"].item()  # held objects are not placed
    assert not env.task.evaluate()["fail"].item()


def test_step_limit_truncates():
    e = RearrangeEnv(num_objects=1, seed=2, max_steps=1)
    td = e.reset()
    assert td["step_count"].item() == 0
    out = e.step(td.set("action", torch.tensor(encode_action(Primitive.PUSH, 0, 0, 0))))["next"]
    assert out["truncated"].item() and out["done"].item() and not out["terminated"].item()
    assert out["step_count"].item() == 1 and e.reset()["step_count"].item() == 0
    e.close()


def test_random_actions_follow_the_live_mask(env):
    """The action spec carries the legal-action mask: env.rollout without a policy acts legally."""
    rollout = env.rollout(8, break_when_any_done=False)
    for action, mask in zip(rollout["action"], rollout["primitive_mask"]):
        assert mask[decode_action(int(action)).primitive]


def _check_mask_flips(batch):
    """Every successful GRASP makes PLACE the only legal primitive, and the next action a PLACE;
    every PLACE makes PUSH and GRASP legal again. Returns the number of successful GRASPs seen."""
    grasps = 0
    primitives = [decode_action(int(a), 4, 64, 64).primitive for a in batch["action"]]
    for t in range(len(primitives)):
        nxt = batch["next"][t]
        if primitives[t] == Primitive.GRASP and nxt["grasp_success"].item():
            grasps += 1
            assert nxt["primitive_mask"].tolist() == [False, False, True]
            if t + 1 < len(primitives) and not nxt["done"].item():
                assert primitives[t + 1] == Primitive.PLACE
        if primitives[t] == Primitive.PLACE:
            assert nxt["primitive_mask"].tolist() == [True, True, False]
    return grasps


def test_live_mask_flips_to_place_after_a_successful_grasp():
    """The oracle's GRASPs succeed: after each, the rollout's and a collector's masks say PLACE
    only, and the env's own random action is a PLACE."""
    e = RearrangeEnv(num_objects=2, seed=5, heightmap_pixels=64, num_rotations=4)
    rollout = e.rollout(4, policy=OraclePolicy(e), break_when_any_done=True)
    assert _check_mask_flips(rollout) >= 1
    e.reset()
    td = e.step(OraclePolicy(e)(e.reset()))["next"]
    assert td["grasp_success"].item()
    for _ in range(20):
        assert decode_action(int(e.rand_action(td.clone())["action"]), 4, 64, 64).primitive == Primitive.PLACE
    collector = Collector(e, policy=OraclePolicy(e), frames_per_batch=4, total_frames=4)
    batch = next(iter(collector))
    collector.shutdown()
    assert _check_mask_flips(batch) >= 1
    e.close()


def test_collector_with_random_legal_policy(env):
    """A collector clones the spec for its default RandomPolicy; RandomLegalPolicy reads the mask."""
    collector = Collector(env, policy=RandomLegalPolicy(env, seed=0), frames_per_batch=3, total_frames=6)
    batches = list(collector)
    collector.shutdown()
    assert sum(b.numel() for b in batches) == 6
    for b in batches:
        for action, mask in zip(b["action"], b["primitive_mask"]):
            assert mask[decode_action(int(action)).primitive]


@pytest.mark.parametrize("scenario,n", [("general", 4), ("swap", 3)])
def test_oracle_completes_an_episode(scenario, n):
    from rearrange.evaluation import run_episode

    e = RearrangeEnv(scenario=scenario, num_objects=n, seed=31)
    record = run_episode(e, OraclePolicy(e))
    e.close()
    assert record.completed and record.final_max_goal_error < 0.05
    assert record.steps <= n + 3


def _fuzzed_action(kind, td, index, n, i):
    """One action of ``kind``; ``index`` (in [0, n / 3)) picks a rotation and a pixel."""
    block, pixels = n // 3, n // 3 // td["rotation_mask"].shape[-1]
    if kind == "legal":  # a legal (primitive, rotation) pair, any pixel
        pairs = td["rotation_mask"].nonzero().tolist()
        primitive, rotation = pairs[i % len(pairs)]
        return torch.tensor((primitive * td["rotation_mask"].shape[-1] + rotation) * pixels + index % pixels)
    if kind == "illegal_primitive":
        illegal = [p for p in range(3) if not td["primitive_mask"][p]]
        return torch.tensor(illegal[i % len(illegal)] * block + index)
    return {
        "too_large": lambda: torch.tensor(n + index),
        "negative": lambda: torch.tensor(-1 - index),
        "float": lambda: torch.tensor(float(index)),
        "nan": lambda: torch.tensor(float("nan")),
        "bool": lambda: torch.tensor(True),
        "batched": lambda: torch.tensor([index, index]),
        "empty": lambda: torch.zeros(0, dtype=torch.int64),
    }[kind]()


def test_fuzzed_actions_are_refused_cleanly_and_the_env_keeps_stepping():
    """Hundreds of seeded random actions of every kind: each refused one raises ValueError and
    leaves the simulation exactly as it was; legal ones step; nothing else is ever raised."""
    e = RearrangeEnv(num_objects=2, seed=9, heightmap_pixels=64, num_rotations=4, max_steps=200)
    n = e.action_spec.n
    generator = torch.Generator().manual_seed(0)
    td = e.reset()
    kinds = ["legal", "illegal_primitive", "too_large", "negative", "float", "nan", "bool", "batched", "empty"]
    refused = stepped = 0
    for i in range(300):
        kind = kinds[0] if i % 40 == 0 else kinds[1 + int(torch.randint(len(kinds) - 1, (), generator=generator))]
        index = int(torch.randint(n // 3, (), generator=generator))  # a rotation and pixel of one primitive
        action = _fuzzed_action(kind, td, index, n, i)
        before = _snapshot(e)
        try:
            out = e.step(td.clone().set("action", action))["next"]
        except ValueError:
            assert kind != "legal", f"a legal action was refused: {action}"
            refused += 1
            after = _snapshot(e)
            np.testing.assert_array_equal(after[0], before[0])
            assert torch.equal(after[1], before[1]) and after[3] == before[3]
            assert all(np.array_equal(after[2][k], before[2][k]) for k in before[2])
            continue
        assert kind == "legal", f"{kind} action {action} was accepted"
        stepped += 1
        td = e.reset() if out["done"].item() else out
    assert refused == 300 - stepped and stepped == 8
    e.close()


def test_place_turns_the_held_object_by_its_rotation_and_unreachable_rotations_are_illegal():
    """PLACE rotation k turns the held object by k * 2 pi / R, measured in the simulator; the
    rotations the Panda's wrist cannot reach from its grasp are illegal (never clipped)."""
    e = RearrangeEnv(num_objects=2, seed=11, heightmap_pixels=128, num_rotations=8)
    try:
        policy = OraclePolicy(e)
        td = e.reset()
        yaws_before_grasp = e.task.object_yaws()  # a yaw change is relative to the object at its grasp
        td = e.step(policy(td))["next"]  # the oracle grasps
        assert td["grasp_success"].item()
        held = e.held_object
        held_yaws = yaws_before_grasp[held]
        place = td["rotation_mask"][2]
        assert td["rotation_mask"][:2].sum() == 0 and 0 < place.sum() < 8  # about half a turn of wrist
        assert bool(place[0])  # no turn is always possible
        illegal = int(np.flatnonzero(~place.numpy())[0])
        snapshot = _snapshot(e)
        with pytest.raises(ValueError, match=f"rotation k={illegal}"):
            e.step(td.clone().set("action", torch.tensor(encode_action(Primitive.PLACE, illegal, 64, 64, 8, 128, 128))))
        assert np.array_equal(_snapshot(e)[0], snapshot[0])
        flat = e.action_spec.mask.reshape(3, 8, 128, 128)
        assert torch.equal(flat.any(-1).any(-1), td["rotation_mask"])  # the spec's mask agrees
        legal = [int(k) for k in np.flatnonzero(place.numpy()) if k != 0]
        k = max(legal, key=lambda k: abs(np.angle(np.exp(2j * np.pi * k / 8))))  # the largest turn
        r, c = world_to_pixel(0.0, 0.0, e.workspace)  # the workspace centre
        e.step(td.clone().set("action", torch.tensor(encode_action(Primitive.PLACE, k, int(r), int(c), 8, 128, 128))))
        turned = np.angle(np.exp(1j * (e.task.object_yaws()[held] - held_yaws)))
        assert abs(np.angle(np.exp(1j * (turned - 2 * np.pi * k / 8)))) < np.deg2rad(10), (k, np.rad2deg(turned))
    finally:
        e.close()


def test_num_objects_max_gives_each_seed_its_own_object_count():
    e = RearrangeEnv(num_objects=2, num_objects_max=3, seed=10, heightmap_pixels=64, num_rotations=4)
    try:
        counts = [int(e.reset()["object_mask"].sum()) for _ in range(3)]  # seeds 10, 11, 12
        assert counts == [2, 3, 2] and len(e.scenario.objects) == 2
        assert [e.config.episode_step_limit(s) for s in (10, 11)] == [12, 18] and e.config.step_limit == 18
    finally:
        e.close()
    for bad in (
        dict(num_objects=3, num_objects_max=2),
        dict(scenario="swap", num_objects=3, num_objects_max=4),
        dict(num_objects=3, num_objects_max=11),
    ):
        with pytest.raises(ValueError, match="num_objects_max"):
            RearrangeEnv(**bad)


def test_an_episode_depends_on_its_seed_alone_not_on_the_episodes_before_it():
    """Each reset rebuilds the scene: the same seed after different predecessors (other seeds,
    other object counts, an episode left unfinished) gives the same record, step for step."""
    from rearrange.evaluation.episodes import play_seed

    def record(env, seed):
        out = play_seed(env, OraclePolicy(env), seed).to_dict()
        out.pop("wall_time_s")
        return out

    kwargs = dict(num_objects=2, num_objects_max=3, heightmap_pixels=64, num_rotations=8, max_steps=6)
    fresh, used = RearrangeEnv(**kwargs), RearrangeEnv(**kwargs)
    try:
        alone = record(fresh, 30)
        used.set_seed(31)
        td = used.reset()
        used.step(OraclePolicy(used)(td))  # an episode left after one primitive
        record(used, 33)
        assert record(used, 30) == alone
        assert alone["primitives"] > 0
    finally:
        fresh.close()
        used.close()


def test_play_stops_at_an_episode_end_unless_it_continues():
    """``play`` (the one stepping loop) ends with the step that ends an episode, or with
    ``continuing=True`` resets and goes on from the next seed's first observation."""
    from rearrange.envs.play import play

    env = RearrangeEnv(num_objects=1, seed=40)
    try:
        policy = OraclePolicy(env)
        items = list(play(env, policy))
        dones = [bool(step["next", "done"]) for step, _ in items]
        assert dones[-1] and not any(dones[:-1]) and items[-1][1] is None
        assert all(following is not None for _, following in items[:-1])
        first_seed = env.scenario.seed
        steps = play(env, policy, continuing=True)
        step, following = next(steps)
        while not bool(step["next", "done"]):
            step, following = next(steps)
        assert env.scenario.seed == first_seed + 2  # the played episode's seed was first_seed + 1
        assert not bool(following["done"]) and following["step_count"].item() == 0
        fresh = RearrangeEnv(num_objects=1, seed=first_seed + 2)
        try:
            expected = fresh.reset()
        finally:
            fresh.close()
        assert torch.equal(following["goal_depth_heightmap"], expected["goal_depth_heightmap"])
        step, _ = next(steps)  # and the loop goes on in the new episode
        assert step["step_count"].item() == 0
    finally:
        env.close()
