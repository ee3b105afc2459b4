"""The executed-only path (the loss's default) equals the full Q maps at the executed elements.

Values and parameter gradients are compared with the full path (``executed_only=False``) in both
modes, with and without the GRASP mirror, with BatchNorm using running statistics (eval mode). In
train mode BatchNorm uses batch statistics: the tests pin down exactly which views each trunk and
head call normalises over, and that the two paths agree whenever no view is dropped.
"""

import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from rearrange.envs.actions import Primitive, encode_action
from rearrange.modules import ExecutedValueNetwork, RearrangeQNet
from rearrange.modules.own_goals import any_rival, free_goal_claimants, free_goal_owners, preferring_rivals
from rearrange.objectives import RearrangementLoss
from rearrange.testing import random_transition

PUSH, GRASP, PLACE = Primitive.PUSH, Primitive.GRASP, Primitive.PLACE
MODES = [
    dict(mode="faithful"),
    dict(mode="fast", fast_frames=4),
    dict(mode="fast", fast_frames=1),
    dict(mode="fast", fast_frames=4, feature_stride=8),
    dict(mode="faithful", eq4=dict(features="frozen")),
    dict(mode="fast", fast_frames=4, eq4=dict(features="frozen")),
    dict(mode="fast", fast_frames=4, eq4=dict(features="pixels")),
]
MODE_IDS = [
    "faithful",
    "fast-F4",
    "fast-F1",
    "fast-F4-stride8",
    "faithful-frozen-place",
    "fast-F4-frozen-place",
    "fast-F4-pixel-place",
]


def qnet(size_rotations=8, **overrides):
    torch.manual_seed(0)
    settings = dict(backbone="resnet18", num_rotations=size_rotations)
    settings.update(overrides)
    return RearrangeQNet(**settings)


def transitions(executed, size, num_rotations, seed=0):
    """Random transitions whose actions are the given (primitive, rotation, row, col)."""
    td = random_transition(len(executed), size, num_rotations, generator=torch.Generator().manual_seed(seed))
    td["action"] = torch.tensor([encode_action(int(p), k, i, j, num_rotations, size, size) for p, k, i, j in executed])
    return td


def with_bn_statistics(net, steps=2, size=32, num_rotations=8):
    """Move BatchNorm's running statistics off their initial 0 / 1, so that eval mode is a real test."""
    net.train()
    with torch.no_grad():
        for seed in range(steps):
            net(random_transition(2, size, num_rotations, generator=torch.Generator().manual_seed(100 + seed)))
    return net.eval()


def loss_and_grads(net, td, executed_only, **options):
    loss = RearrangementLoss(net, executed_only=executed_only, **options)
    assert loss.uses_executed_path is executed_only
    net.zero_grad(set_to_none=True)
    sample = td.clone()
    out = loss(sample)
    out["loss"].backward()
    grads = {name: None if p.grad is None else p.grad.clone() for name, p in net.named_parameters()}
    return out, sample["td_error"], grads


def assert_same_grads(full, executed):
    for name, g in full.items():
        e = executed[name]
        if g is None or not g.abs().max() > 0:
            assert e is None or not e.abs().max() > 0, name  # nothing reached it in the full path either
            continue
        assert e is not None, name
        torch.testing.assert_close(e, g, atol=1e-5 * max(1.0, g.abs().max().item()), rtol=1e-4, msg=name)


@pytest.mark.parametrize("settings", MODES, ids=MODE_IDS)
@pytest.mark.parametrize(
    "grasp_correlation,push_correlation,similarity",
    [
        (True, False, "shared"),
        (False, False, "shared"),
        (True, True, "shared"),
        (True, True, "pixels"),
        (True, True, "pixel_shapes"),
    ],
)
def test_executed_values_equal_the_full_maps(settings, grasp_correlation, push_correlation, similarity):
    size, num_rotations = 32, 8
    net = with_bn_statistics(
        qnet(
            num_rotations,
            eq3=dict(grasp=grasp_correlation, push=push_correlation, similarity=similarity),
            **settings,
        )
    )
    executed = [(PUSH, 3, 5, 30), (GRASP, 5, 16, 17), (PLACE, 6, 12, 20), (GRASP, 0, 31, 0)]
    td = transitions(executed, size, num_rotations)

    # K = 3 actions per sample: the executed one, its mirror k + R/2 and another primitive elsewhere
    def flat(p, k, i, j):
        return encode_action(p, k % num_rotations, i, j, num_rotations, size, size)

    half = num_rotations // 2
    actions = torch.tensor(
        [[flat(p, k, i, j), flat(p, k + half, i, j), flat((p + 1) % 3, 3 * k + 1, j, i)] for p, k, i, j in executed]
    )
    with torch.no_grad():
        full = net(td.clone())["action_value"].flatten(1).gather(1, actions)
        values = net.executed_values(td, actions)
        single = net.executed_values(td, actions[:, 0])
    assert values.shape == (4, 3) and single.shape == (4,)
    torch.testing.assert_close(values, full, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(single, full[:, 0], atol=1e-5, rtol=1e-5)
    with torch.no_grad():  # any batch shape, as forward
        nested = net.executed_values(td.reshape(2, 2), actions.reshape(2, 2, 3))
    torch.testing.assert_close(nested.reshape(4, 3), full, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("settings", MODES, ids=MODE_IDS)
@pytest.mark.parametrize("symmetric_grasp", [False, True])
def test_loss_values_and_gradients_equal_the_full_path(settings, symmetric_grasp):
    size, num_rotations = 32, 8
    net = with_bn_statistics(qnet(num_rotations, **settings))  # BatchNorm: running statistics
    executed = [(PUSH, 1, 5, 30), (GRASP, 2, 16, 17), (PLACE, 7, 12, 20), (GRASP, 5, 30, 1), (PUSH, 6, 0, 31)]
    td = transitions(executed, size, num_rotations)
    options = dict(symmetric_grasp=symmetric_grasp)
    out_full, error_full, grads_full = loss_and_grads(net, td, False, **options)
    out_exec, error_exec, grads_exec = loss_and_grads(net, td, True, **options)
    for key in out_full.keys():
        torch.testing.assert_close(out_exec[key], out_full[key], atol=1e-5, rtol=1e-5, msg=key)
    torch.testing.assert_close(error_exec, error_full, atol=1e-5, rtol=1e-5)
    assert_same_grads(grads_full, grads_exec)
    reached = {name.split(".")[1] for name, g in grads_exec.items() if g is not None and g.abs().max() > 0}
    assert reached == {"features", "push_head", "grasp_head", "place_head"}


def batch_norm_batches(net):
    """Record, per trunk or head call, how many views (images or feature maps) it was given."""
    calls = []
    for name in ("features", "push_head", "grasp_head"):
        module = getattr(net.network, name)
        module.register_forward_pre_hook(lambda _, args, name=name: calls.append((name, args[0].shape[0])))
    return calls


def test_train_mode_batch_norm_normalises_over_the_executed_views_only():
    # fast, F = 4 frames of R/F = 2 steps; k = 2 f + s. GRASP at k = 3 (f 1, s 1) and its mirror k = 7 (f 3, s 1)
    size, num_rotations = 64, 8
    net = qnet(num_rotations, mode="fast", fast_frames=4).train()
    td = transitions([(PUSH, 4, 10, 20), (GRASP, 3, 30, 31), (PLACE, 1, 40, 12)], size, num_rotations)
    calls = batch_norm_batches(net)
    RearrangementLoss(net, symmetric_grasp=True)(td.clone())["loss"].backward()
    # trunks: current (PUSH 1 view, GRASP 2), goal (GRASP 2 for Eq. 3, PLACE all 4), pre-grasp (PLACE 4);
    # heads: PUSH at step 0 (1 map), GRASP at step 1 (2 maps, k and its mirror)
    assert calls == [("features", 3), ("features", 6), ("features", 4), ("push_head", 1), ("grasp_head", 2)]
    calls.clear()
    RearrangementLoss(net, symmetric_grasp=True, executed_only=False)(td.clone())
    # the full path: every sample's every frame per observation, every frame at each of the 2 steps
    assert calls == [("features", 12)] * 3 + [("push_head", 12)] * 2 + [("grasp_head", 12)] * 2


@pytest.mark.parametrize("case", ["one PUSH, fast F=1", "PLACE only, faithful", "PLACE only, fast F=4"])
def test_train_mode_agrees_with_the_full_path_when_no_view_is_dropped(case):
    # BatchNorm then sees the same batches in both paths, so even batch statistics agree
    size, num_rotations = 64, 4
    if case.startswith("one PUSH"):
        net, executed = qnet(num_rotations, mode="fast", fast_frames=1), [(PUSH, 3, 20, 41)]
    else:
        mode = dict(mode="faithful") if "faithful" in case else dict(mode="fast", fast_frames=4)
        net, executed = qnet(num_rotations, **mode), [(PLACE, 1, 20, 41), (PLACE, 2, 33, 9)]
    td = transitions(executed, size, num_rotations)
    net.train()
    state = {k: v.clone() for k, v in net.state_dict().items()}
    out_full, error_full, grads_full = loss_and_grads(net, td, False)
    net.load_state_dict(state)  # the same running statistics for the second call
    out_exec, error_exec, grads_exec = loss_and_grads(net, td, True)
    torch.testing.assert_close(out_exec["loss"], out_full["loss"], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(error_exec, error_full, atol=1e-5, rtol=1e-5)
    assert_same_grads(grads_full, grads_exec)


def test_train_mode_differs_from_the_full_path_only_through_batch_statistics():
    size, num_rotations = 64, 8
    net = qnet(num_rotations, mode="fast", fast_frames=4)
    td = transitions([(PUSH, 4, 10, 20), (GRASP, 3, 30, 31)], size, num_rotations)
    actions = td["action"]
    net.train()
    with torch.no_grad():
        full = net(td.clone())["action_value"].flatten(1).gather(1, actions.unsqueeze(1)).squeeze(1)
        executed = net.executed_values(td, actions)
    assert not torch.allclose(executed, full, atol=1e-4)  # different batches, different statistics
    for module in net.modules():  # the same network with every BatchNorm on fixed statistics
        if isinstance(module, nn.modules.batchnorm._BatchNorm):
            module.eval()
    with torch.no_grad():
        full = net(td.clone())["action_value"].flatten(1).gather(1, actions.unsqueeze(1)).squeeze(1)
        executed = net.executed_values(td, actions)
    torch.testing.assert_close(executed, full, atol=1e-5, rtol=1e-5)


def test_other_value_networks_use_the_full_maps():
    class Maps(nn.Module):
        def forward(self, color):
            return color.new_zeros(color.shape[0], 3, 2, *color.shape[-2:])

    class ExecutedMaps(TensorDictModule):  # the protocol is structural: no need to be a RearrangeQNet
        def action_value_shape(self, tensordict):
            return torch.Size((3, 2, *tensordict.get("color_heightmap").shape[-2:]))

        def executed_values(self, tensordict, action):
            return torch.zeros(action.shape)

    table = TensorDictModule(Maps(), in_keys=["color_heightmap"], out_keys=["action_value"])
    assert not isinstance(table, ExecutedValueNetwork)
    assert RearrangementLoss(table).uses_executed_path is False
    executed_table = ExecutedMaps(Maps(), in_keys=["color_heightmap"], out_keys=["action_value"])
    assert RearrangementLoss(executed_table).uses_executed_path is True
    net = qnet(4, mode="fast")
    assert isinstance(net, ExecutedValueNetwork)
    assert RearrangementLoss(net).uses_executed_path is True
    assert RearrangementLoss(net, executed_only=False).uses_executed_path is False
    with pytest.raises(ValueError, match="executed_only='yes' must be True or False"):
        RearrangementLoss(net, executed_only="yes")
    with pytest.raises(ValueError, match=r"action must be int64 \[\*B\] or \[\*B, K\]"):
        net.executed_values(random_transition(2, 32, 4), torch.zeros(3, dtype=torch.long))


def test_the_executed_maps_plan_groups_actions_by_the_map_they_read():
    from rearrange.modules.executed_plan import needed_views, plan_executed_maps

    r, h, w = 4, 8, 8
    actions = torch.tensor(
        [
            [encode_action(Primitive.GRASP, 1, 2, 3, r, h, w), encode_action(Primitive.GRASP, 3, 2, 3, r, h, w)],
            [encode_action(Primitive.PUSH, 1, 0, 0, r, h, w), encode_action(Primitive.PUSH, 1, 7, 7, r, h, w)],
            [encode_action(Primitive.PLACE, 2, 4, 5, r, h, w), encode_action(Primitive.PLACE, 0, 1, 1, r, h, w)],
        ]
    )
    plan = plan_executed_maps(actions, r, h, w)
    assert plan.pixel[Primitive.GRASP] == {(0, 1): [(0, 2, 3)], (0, 3): [(1, 2, 3)]}
    assert plan.pixel[Primitive.PUSH] == {(1, 1): [(2, 0, 0), (3, 7, 7)]}  # one map, read twice
    assert plan.place == {2: [(4, 2, 4, 5), (5, 0, 1, 1)]}
    # F = 2 frames of R / F = 2 steps: rotation k lies in frame k // 2
    views = needed_views(plan, 2, 2, push_reads_goal=False, grasp_reads_goal=True, place_has_own_trunks=True)
    assert views["current"] == {(0, 0), (0, 1), (1, 0)}
    assert views["correlated"] == {(0, 0), (0, 1)}  # GRASP reads the goal (Eq. 3), PUSH does not
    assert views["place"] == {(2, 0), (2, 1)}  # Eq. 4 pairs every frame
    assert views["goal"] == views["correlated"]  # PLACE has its own trunks for the goal
    shared = needed_views(plan, 2, 2, push_reads_goal=True, grasp_reads_goal=False, place_has_own_trunks=False)
    assert shared["correlated"] == {(1, 0)} and shared["goal"] == {(1, 0), (2, 0), (2, 1)}


@pytest.mark.parametrize(
    "free_goal_claims,claimants,blocker_frames,rivals",
    [
        (False, "standing", "each", "anyone"),
        (True, "standing", "each", "anyone"),
        (True, "standing", "first", "anyone"),
        (True, "anywhere", "each", "anyone"),
        (True, "standing", "first", "preferring"),
    ],
)
def test_executed_values_equal_the_full_maps_with_the_uncontested_parts(
    free_goal_claims, claimants, blocker_frames, rivals
):
    """Eq. 3's blockers (with and without free-goal claims, of either rule; found in each frame, or in
    frame 0 and turned: the executed values find each frame's own; with either rival rule) and Eq. 4's
    uncontested own goal (``rearrange.modules.own_goals``) on both paths."""
    size, num_rotations = 32, 8
    settings = dict(mode="fast", fast_frames=4, feature_stride=8)
    eq3 = dict(similarity="pixel_heights", uncontested=True, free_goal_claims=free_goal_claims)
    eq3.update(claimants=claimants, blocker_frames=blocker_frames, rivals=rivals)
    eq4 = dict(features="pixels", pixel_stride=4, crop_cells=3, template="outlined", own_goal="uncontested")
    net = with_bn_statistics(qnet(num_rotations, eq3=eq3, eq4=eq4, **settings))
    executed = [(PUSH, 3, 5, 30), (GRASP, 5, 16, 17), (PLACE, 6, 12, 20), (GRASP, 0, 31, 0)]
    td = transitions(executed, size, num_rotations)
    actions = torch.tensor([encode_action(p, k, i, j, num_rotations, size, size) for p, k, i, j in executed])
    blockers = []
    source = net.module.eq3_similarity
    rule = {"standing": free_goal_claimants, "anywhere": free_goal_owners}[claimants]
    assert source.claims is (rule if free_goal_claims else None)  # the config's rule reaches Eq. 3
    assert source.rivals is {"anyone": any_rival, "preferring": preferring_rivals}[rivals]
    real = source.blockers
    source.blockers = lambda *maps: blockers.append(real(*maps)) or blockers[-1]
    with torch.no_grad():
        full = net(td.clone())["action_value"].flatten(1).gather(1, actions[:, None])[:, 0]
        values = net.executed_values(td, actions)
    assert blockers[0].any()  # the random scenes do have blockers: the comparison sees them
    # a decision finds them in all 4 frames of its 4 samples, or in frame 0 alone
    assert blockers[0].shape[0] == {"each": 16, "first": 4}[blocker_frames]
    torch.testing.assert_close(values, full, atol=1e-5, rtol=1e-5)
    with torch.no_grad():  # a batch whose actions need no Eq. 3 (PLACEs only): no maps to add blockers to
        places = net.executed_values(td[2:3], actions[2:3])
    torch.testing.assert_close(places, full[2:3], atol=1e-5, rtol=1e-5)
