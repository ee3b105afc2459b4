"""One backward pass through the real network changes only what the executed outputs reach.

Both paths of the loss: the full maps (where the gradient of the Q maps themselves is checked) and
the executed-only default (which computes no other output; the same parameters must change).
"""

import pytest
import torch

from rearrange.envs.actions import Primitive, encode_action
from rearrange.modules import RearrangeQNet
from rearrange.objectives import RearrangementLoss
from rearrange.testing import random_transition

R = 4
# 2 x 2 feature cells at least: executed-only in train mode needs > 1 value per BatchNorm channel (see
# executed_values), and a 1 x 1 map centred for Eq. 3/4 (correlation.centre) is all zeros
SIZES = {False: 64, True: 64}


def transitions(primitives, size, seed=0):
    td = random_transition(len(primitives), size, R, generator=torch.Generator().manual_seed(seed))
    td["action"] = torch.tensor(
        [encode_action(int(p), (n + 1) % R, 7 + n, 20 - n, R, size, size) for n, p in enumerate(primitives)]
    )
    return td


def one_step(mode, primitives, executed_only):
    torch.manual_seed(0)
    qnet = RearrangeQNet(backbone="resnet18", mode=mode, num_rotations=R).train()
    q_maps = {}

    def keep_q(module, inputs, output):
        output.retain_grad()
        q_maps["q"] = output

    qnet.network.register_forward_hook(keep_q)
    loss = RearrangementLoss(qnet, executed_only=executed_only)
    td = transitions(primitives, SIZES[executed_only])
    before = {name: p.detach().clone() for name, p in qnet.named_parameters()}
    loss(td)["loss"].backward()
    torch.optim.SGD(qnet.parameters(), lr=0.1).step()
    changed = {name for name, p in qnet.named_parameters() if not torch.equal(p, before[name])}
    assert ("q" in q_maps) is not executed_only  # the executed-only path never builds the full maps
    return qnet, td, q_maps["q"].grad if "q" in q_maps else None, changed


def assert_gradient_only_at_executed(q_grad, td):
    if q_grad is None:  # executed-only: no other output exists
        return
    nonzero = q_grad.flatten(1).ne(0)
    assert nonzero.sum(1).tolist() == [1] * len(td)
    assert nonzero.nonzero()[:, 1].tolist() == td["action"].tolist()


@pytest.mark.parametrize("executed_only", [False, True])
def test_push_and_grasp_samples_leave_the_place_head_untouched(executed_only):
    for mode in ("fast", "faithful"):
        qnet, td, q_grad, changed = one_step(mode, [Primitive.PUSH, Primitive.GRASP, Primitive.PUSH], executed_only)
        assert_gradient_only_at_executed(q_grad, td)
        heads = {name.split(".")[1] for name in changed if not name.startswith("module.features")}
        assert heads == {"push_head", "grasp_head"}, (mode, heads)
        assert any(name.startswith("module.features.color_trunk") for name in changed)
        assert any(name.startswith("module.features.depth_trunk") for name in changed)


@pytest.mark.parametrize("executed_only", [False, True])
def test_push_samples_reach_only_the_push_head_and_trunks(executed_only):
    qnet, td, q_grad, changed = one_step("fast", [Primitive.PUSH, Primitive.PUSH], executed_only)
    assert_gradient_only_at_executed(q_grad, td)
    assert not any("grasp_head" in name or "place_head" in name for name in changed)
    push_params = {name for name, _ in qnet.named_parameters() if "push_head" in name}
    assert push_params <= changed


@pytest.mark.parametrize("executed_only", [False, True])
def test_place_samples_reach_only_the_place_head_and_trunks(executed_only):
    qnet, td, q_grad, changed = one_step("fast", [Primitive.PLACE, Primitive.PLACE], executed_only)
    assert_gradient_only_at_executed(q_grad, td)
    assert {"module.place_head.scale", "module.place_head.bias"} <= changed
    assert not any("push_head" in name or "grasp_head" in name for name in changed)
    assert any(name.startswith("module.features") for name in changed)
