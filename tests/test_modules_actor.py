"""The actor masks illegal primitives, picks the flat argmax, and explores over legal actions only."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from rearrange.envs.actions import Primitive, decode_action, encode_action
from rearrange.modules import (
    GoalMatch,
    RearrangeActor,
    RearrangeQNet,
    action_spec,
    add_exploration,
    mask_action_values,
    put_back_grasps,
    tried_repeats,
)
from rearrange.testing import random_observation

R, SIZE = 4, 8


class FixedQ(nn.Module):
    """A stand-in Q network that returns given Q maps (to know the right answer)."""

    def __init__(self, q):
        super().__init__()
        self.register_buffer("q", q)

    def forward(self, color):
        return self.q.expand(*color.shape[:-3], *self.q.shape)


def fixed_actor(q):
    return RearrangeActor(
        TensorDictModule(FixedQ(q), in_keys=["color_heightmap"], out_keys=["action_value"]),
        action_spec(R, SIZE, SIZE),
        num_rotations=R,
    )


def test_greedy_action_is_the_best_legal_one():
    q = torch.zeros(3, R, SIZE, SIZE)
    q[Primitive.PLACE, 2, 5, 6] = 9.0  # the global best, but PLACE is illegal when not holding
    q[Primitive.GRASP, 1, 3, 4] = 5.0
    q[Primitive.PUSH, 3, 0, 7] = 2.0
    td = TensorDict(
        {
            "color_heightmap": torch.zeros(3, 3, SIZE, SIZE),
            "primitive_mask": torch.tensor([[True, True, False], [True, False, False], [False, False, True]]),
        },
        [3],
    )
    out = fixed_actor(q)(td)
    assert out["action"].dtype == torch.int64 and out["action"].shape == (3,)
    expected = [
        encode_action(1, 1, 3, 4, R, SIZE, SIZE),
        encode_action(0, 3, 0, 7, R, SIZE, SIZE),
        encode_action(2, 2, 5, 6, R, SIZE, SIZE),
    ]
    assert out["action"].tolist() == expected
    assert out["chosen_action_value"].squeeze(-1).tolist() == [5.0, 2.0, 9.0]
    masked = out["masked_action_value"].view(3, 3, R, SIZE, SIZE)
    assert torch.isneginf(masked[0, Primitive.PLACE]).all() and torch.isneginf(masked[1, 1:]).all()
    assert out["action_mask"].shape == (3, 3 * R * SIZE * SIZE)


def test_exploration_draws_only_legal_primitives():
    q = torch.randn(3, R, SIZE, SIZE)
    policy = add_exploration(fixed_actor(q), eps_init=1.0, eps_end=1.0)  # always random
    mask = torch.tensor([[True, True, False]] * 300 + [[False, False, True]] * 100)
    td = TensorDict({"color_heightmap": torch.zeros(400, 3, SIZE, SIZE), "primitive_mask": mask}, [400])
    primitive = decode_action(policy(td)["action"], R, SIZE, SIZE).primitive
    assert set(primitive[:300].tolist()) == {0, 1}  # both legal ones are explored...
    assert (primitive[300:] == Primitive.PLACE).all()  # ...and nothing else
    greedy = add_exploration(fixed_actor(q), eps_init=0.0, eps_end=0.0)(td.clone())["action"]
    assert torch.equal(greedy, fixed_actor(q)(td.clone())["action"])


def test_actor_runs_the_real_network_on_a_batch():
    qnet = RearrangeQNet(backbone="resnet18", mode="fast", num_rotations=R).eval()
    actor = RearrangeActor(qnet, action_spec(R, 32, 32))
    td = random_observation([2, 3], 32)
    with torch.no_grad():
        out = actor(td)
    action = decode_action(out["action"], R, 32, 32)
    assert out["action"].shape == (2, 3)
    assert td["primitive_mask"].gather(-1, action.primitive.unsqueeze(-1)).all()


def test_weights_copied_in_as_a_collector_does_empty_the_feature_caches():
    """TorchRL's weight sync writes new weights into a worker's actor through ``.data``, which torch's
    version counters miss, so the worker's cached goal features would outlive its old weights;
    ``mark_weights_changed`` on the sender (carried by the sync) makes the worker drop them."""
    torch.manual_seed(0)

    def actor():
        return RearrangeActor(
            RearrangeQNet(backbone="resnet18", mode="fast", num_rotations=R).eval(), action_spec(R, 32, 32)
        )

    learner, worker = actor(), actor()
    goal_cache = worker.module[0].module.goal_cache
    td = random_observation([], 32, holding=False)

    def sync():
        TensorDict.from_module(worker).data.update_(TensorDict.from_module(learner).data)

    def act(a):
        with torch.no_grad():
            return a(td.clone())["action_value"]

    sync()
    act(worker)
    with torch.no_grad():
        for p in learner.parameters():
            p.add_(0.1 * torch.randn_like(p))
    sync()
    misses = goal_cache.misses
    act(worker)
    assert goal_cache.misses == misses  # unmarked: the goal features of the old weights are served
    learner.mark_weights_changed()
    sync()
    assert torch.equal(act(worker), act(learner))
    assert goal_cache.misses == misses + 1  # computed again, with the new weights


def test_a_sample_with_no_legal_primitive_is_an_error():
    with pytest.raises(ValueError, match="allows no action"):
        mask_action_values(torch.zeros(2, 3, R, SIZE, SIZE), torch.tensor([[True, False, False], [False] * 3]))


def test_rotation_mask_makes_single_place_rotations_illegal():
    q = torch.zeros(1, 3, R, SIZE, SIZE)
    q[0, 2, 1] = 5.0  # the best PLACE rotation ...
    q[0, 2, 2] = 1.0
    holding = torch.tensor([[False, False, True]])
    rotations = torch.zeros(1, 3, R, dtype=torch.bool)
    rotations[0, 2, 2] = True  # ... is out of the wrist's reach; only rotation 2 is legal
    masked, mask = mask_action_values(q, holding, rotations)
    assert mask.sum() == SIZE * SIZE
    best = decode_action(masked.argmax(-1), R, SIZE, SIZE)
    assert int(best.primitive) == 2 and int(best.rotation) == 2
    assert decode_action(mask_action_values(q, holding)[0].argmax(-1), R, SIZE, SIZE).rotation == 1


def test_actor_takes_the_env_action_spec_and_refuses_one_that_does_not_fit():
    qnet = RearrangeQNet(backbone="resnet18", mode="fast", num_rotations=R)
    assert RearrangeActor(qnet, action_spec(R, 32, 32)).action_dims == (R, 32, 32)
    with pytest.raises(ValueError, match="not 3 \\* R \\* H \\* H"):
        RearrangeActor(qnet, action_spec(R + 2, 32, 32))
    with pytest.raises(ValueError, match="must be the flat action's Categorical spec"):
        RearrangeActor(qnet, (32, 32))


def test_tried_repeats_cover_a_disc_of_the_same_primitive_and_rotation_and_both_grasp_turns():
    push = encode_action(Primitive.PUSH, 1, 2, 2, R, SIZE, SIZE)
    grasp = encode_action(Primitive.GRASP, 1, 6, 6, R, SIZE, SIZE)
    skipped = tried_repeats(torch.tensor([[push, grasp, -1], [-1, -1, -1]]), (3, R, SIZE, SIZE), radius=1)
    assert skipped.shape == (2, 3, R, SIZE, SIZE) and not skipped[1].any()
    push_disc = skipped[0, Primitive.PUSH, 1]
    assert push_disc.sum() == 5 and push_disc[2, 2] and push_disc[1, 2] and push_disc[2, 3] and not push_disc[1, 1]
    assert not skipped[0, Primitive.PUSH, [0, 2, 3]].any()  # another push direction may still do something
    grasp_rotations = skipped[0, Primitive.GRASP].flatten(1).any(-1).tolist()
    assert grasp_rotations == [False, True, False, True]  # k and k + R/2 are one parallel-jaw grasp
    assert not skipped[0, Primitive.PLACE].any()


def test_put_back_grasps_cover_every_rotation_of_a_grasp_on_the_mask_and_nothing_else():
    mask = torch.zeros(2, 1, SIZE, SIZE, dtype=torch.bool)
    mask[0, 0, 2:4, 5] = True
    skipped = put_back_grasps(mask, (3, R, SIZE, SIZE))
    assert skipped.shape == (2, 3, R, SIZE, SIZE) and not skipped[1].any()
    assert skipped[0, Primitive.GRASP].sum() == 2 * R and skipped[0, Primitive.GRASP, :, 3, 5].all()
    assert not skipped[0, Primitive.PUSH].any() and not skipped[0, Primitive.PLACE].any()
    for bad in (mask[:, 0], torch.zeros(2, 2, SIZE, SIZE, dtype=torch.bool), mask[..., :-1]):
        with pytest.raises(ValueError, match=r"expected a pixel mask \[\*B, 1,"):
            put_back_grasps(bad, (3, R, SIZE, SIZE))


def test_skipping_never_leaves_a_sample_without_a_legal_action():
    q = torch.randn(1, 3, R, SIZE, SIZE)
    holding = torch.tensor([[False, False, True]])
    everything = torch.ones(1, 3, R, SIZE, SIZE, dtype=torch.bool)
    masked, mask = mask_action_values(q, holding, skipped=everything)
    assert torch.equal(mask, mask_action_values(q, holding)[1])  # nothing left to skip to: mask as without
    some = torch.zeros_like(everything)
    some[0, Primitive.PLACE, :, :4] = True
    _, mask = mask_action_values(q, holding, skipped=some)
    assert mask.sum() == R * SIZE * SIZE // 2


def _table_with_blocks(size, blocks):
    """Colour and depth heightmaps [1, 3|1, size, size] of a grey table with coloured boxes at
    ``blocks`` [(row, col, rgb)], each 8 x 8 pixels and 3 cm tall."""
    color = torch.full((1, 3, size, size), 0.5)
    depth = torch.zeros(1, 1, size, size)
    for row, col, rgb in blocks:
        color[0, :, row : row + 8, col : col + 8] = torch.tensor(rgb).view(3, 1, 1)
        depth[0, 0, row : row + 8, col : col + 8] = 0.03
    return color, depth


def test_goal_match_skips_grasps_on_an_object_at_its_goal_and_only_there():
    size = 48  # 6 x 6 cells of 8 pixels
    red, blue = (0.9, 0.1, 0.1), (0.1, 0.2, 0.9)
    # red is where the goal has it; blue lies at (8, 32) but belongs at (32, 32)
    color, depth = _table_with_blocks(size, [(8, 8, red), (8, 32, blue)])
    goal_color, goal_depth = _table_with_blocks(size, [(8, 8, red), (32, 32, blue)])
    matched = GoalMatch(0.9, stride=8, window=3)(color, depth, goal_color, goal_depth)
    assert matched.shape == (1, 1, size, size) and matched.dtype == torch.bool
    assert matched[0, 0, 8:16, 8:16].all()  # the placed red block
    assert not matched[0, 0, 8:16, 32:40].any()  # the misplaced blue block

    q = torch.zeros(3, R, size, size)
    q[Primitive.GRASP, 1, 11, 12] = 5.0  # on the placed red block: the best GRASP
    q[Primitive.GRASP, 2, 12, 35] = 4.0  # on the misplaced blue one
    observation = TensorDict(
        {
            "color_heightmap": color,
            "depth_heightmap": depth,
            "goal_color_heightmap": goal_color,
            "goal_depth_heightmap": goal_depth,
            "primitive_mask": torch.tensor([[True, True, False]]),
        },
        [1],
    )
    qnet = TensorDictModule(FixedQ(q), in_keys=["color_heightmap"], out_keys=["action_value"])
    plain = RearrangeActor(qnet, action_spec(R, size, size), num_rotations=R)
    matching = RearrangeActor(qnet, action_spec(R, size, size), num_rotations=R, goal_match=GoalMatch(0.9, 8, 3))
    assert plain(observation.clone())["action"].item() == encode_action(1, 1, 11, 12, R, size, size)
    out = matching(observation.clone())
    assert out["action"].item() == encode_action(1, 2, 12, 35, R, size, size)
    assert torch.equal(out["goal_match_mask"], matched)


@pytest.mark.parametrize("threshold", [0.0, 1.5, -0.1, True])
def test_goal_match_refuses_a_threshold_outside_0_1(threshold):
    with pytest.raises(ValueError, match=r"must be in \(0, 1\]"):
        GoalMatch(threshold)
