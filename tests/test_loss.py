"""RearrangementLoss equals hand-computed Huber values per primitive, with masking and the options."""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import HardUpdate, ValueEstimators

from rearrange.envs.actions import encode_action
from rearrange.modules import QNetConfig
from rearrange.objectives import RearrangementLoss, huber_loss

R, SIZE = 4, 4


class TableQ(nn.Module):
    """Q maps that are a parameter table [B, 3, R, H, W]: the loss's inputs are then known exactly."""

    def __init__(self, table):
        super().__init__()
        self.table = nn.Parameter(table)

    def forward(self, color):
        return self.table[: color.shape[0]]


def table_loss(table, **options):
    network = TensorDictModule(TableQ(table), in_keys=["color_heightmap"], out_keys=["action_value"])
    return RearrangementLoss(network, **options), network


EXECUTED = [(0, 1, 2, 3), (0, 3, 0, 0), (1, 2, 1, 1), (2, 0, 3, 3), (2, 1, 0, 2)]  # PUSH PUSH GRASP PLACE PLACE
Q_EXECUTED = [0.2, 3.0, 0.5, -1.5, 0.9]
REWARD = [0.5, 0.5, 1.0, 0.1, -0.2]


def batch(table_fill=0.0):
    table = torch.full((5, 3, R, SIZE, SIZE), table_fill)
    actions = []
    for n, ((p, k, i, j), value) in enumerate(zip(EXECUTED, Q_EXECUTED)):
        table[n, p, k, i, j] = value
        actions.append(encode_action(p, k, i, j, R, SIZE, SIZE))
    td = TensorDict(
        {
            "color_heightmap": torch.zeros(5, 3, SIZE, SIZE),
            "action": torch.tensor(actions),
            "next": {
                "color_heightmap": torch.zeros(5, 3, SIZE, SIZE),
                "reward": torch.tensor(REWARD).unsqueeze(-1),
                "done": torch.zeros(5, 1, dtype=torch.bool),
                "terminated": torch.zeros(5, 1, dtype=torch.bool),
                "primitive_mask": torch.ones(5, 3, dtype=torch.bool),
            },
        },
        [5],
    )
    return table, td


def test_eq2_huber():
    error = torch.tensor([0.0, 0.5, 0.999, 1.0, 3.0])
    torch.testing.assert_close(huber_loss(error, torch.zeros(5)), torch.tensor([0.0, 0.125, 0.999**2 / 2, 0.5, 2.5]))


def test_loss_equals_hand_computed_huber_per_primitive():
    table, td = batch()
    loss, _ = table_loss(table)
    out = loss(td)
    # errors 0.3, 2.5 | 0.5 | 1.6, 1.1 -> Huber 0.045, 2.0 | 0.125 | 1.1, 0.6
    assert math.isclose(out["loss_push"].item(), (0.045 + 2.0) / 2, rel_tol=1e-5)
    assert math.isclose(out["loss_grasp"].item(), 0.125, rel_tol=1e-5)
    assert math.isclose(out["loss_place"].item(), (1.1 + 0.6) / 2, rel_tol=1e-5)
    assert math.isclose(out["loss"].item(), 1.0225 + 0.125 + 0.85, rel_tol=1e-5)
    assert out["count_push"] == 2 and out["count_grasp"] == 1 and out["count_place"] == 2
    torch.testing.assert_close(td["td_error"], torch.tensor([0.3, 2.5, 0.5, 1.6, 1.1]))


def test_absent_primitive_is_exactly_zero_and_other_outputs_get_no_gradient():
    table, td = batch(table_fill=float("nan"))  # NaN everywhere except at the executed elements
    only_push = td[:2]
    loss, network = table_loss(table)
    out = loss(only_push)
    assert out["loss_grasp"].item() == 0.0 and out["loss_place"].item() == 0.0
    assert math.isclose(out["loss"].item(), 1.0225, rel_tol=1e-5)
    out["loss"].backward()
    grad = network.module.table.grad
    assert grad.isfinite().all()
    nonzero = grad.flatten(1).ne(0).nonzero().tolist()
    assert nonzero == [[0, only_push["action"][0].item()], [1, only_push["action"][1].item()]]


def test_symmetric_grasp_also_trains_the_opposite_rotation():
    table, td = batch()
    table[2, 1, 0, 1, 1] = 1.4  # k + R/2 = 0 for the GRASP at k = 2: error 0.4 -> Huber 0.08
    loss, network = table_loss(table, symmetric_grasp=True)
    out = loss(td)
    assert math.isclose(out["loss_grasp"].item(), (0.125 + 0.08) / 2, rel_tol=1e-5)
    assert math.isclose(out["loss_push"].item(), 1.0225, rel_tol=1e-5)  # PUSH is not symmetric
    out["loss_grasp"].backward()
    assert network.module.table.grad[2].ne(0).sum() == 2


def test_priority_weights_scale_each_sample():
    table, td = batch()
    td["priority_weight"] = torch.tensor([1.0, 2.0, 1.0, 1.0, 1.0])
    out = table_loss(table)[0](td)
    assert math.isclose(out["loss_push"].item(), (0.045 + 2 * 2.0) / 2, rel_tol=1e-5)


def test_td0_target_uses_the_target_network_and_only_legal_next_actions():
    table, td = batch()
    table[:, 0, 0, 0, 0] = torch.tensor([0.1, 0.4, 0.2, 0.3, 0.3])  # the next state sees the same table
    table[:, 2, 3, 2, 1] = 5.0  # a better PLACE, illegal in the next state of samples 0 to 3
    td["next", "primitive_mask"][:4] = torch.tensor([True, True, False])
    td["next", "terminated"][4] = True
    td["next", "done"][4] = True
    loss, network = table_loss(table.clone(), delay_value=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.5)
    HardUpdate(loss, value_network_update_interval=1000)  # the target is copied only every 1000 steps
    with torch.no_grad():
        network.module.table.add_(100.0)  # the online network moves; the target copy does not
    out = loss(td)
    # maxima of each sample's table over PUSH and GRASP (PLACE's 5.0 and -1.5 are illegal)
    next_value = torch.tensor([0.2, 3.0, 0.5, 0.3, 0.0])
    target = torch.tensor(REWARD) + 0.5 * next_value
    target[4] = REWARD[4]  # terminated
    predicted = torch.tensor(Q_EXECUTED) + 100.0
    torch.testing.assert_close(td["td_error"], (predicted - target).abs())
    assert out["loss"].isfinite()


def test_estimator_and_key_options_are_validated():
    table, td = batch()
    loss, _ = table_loss(table)
    with pytest.raises(ValueError, match=r"value_type=.*TD1.*allowed \[ValueEstimators.TD0\]"):
        loss.make_value_estimator(ValueEstimators.TD1, gamma=0.5)
    with pytest.raises(ValueError, match="gamma=None must be given"):
        loss.make_value_estimator(ValueEstimators.TD0)
    td.rename_key_(("next", "reward"), ("next", "r"))
    loss.set_keys(reward="r", priority="priority")
    loss(td)
    assert "priority" in td.keys()
    with pytest.raises(ValueError, match="delta=0"):
        table_loss(table, delta=0)


def test_the_loss_takes_a_built_network_and_declares_what_it_writes():
    """As TorchRL's DQNLoss: a built network in (the switches are the network's own), out_keys = the
    keys of its output."""
    with pytest.raises(ValueError, match="build the network first"):
        RearrangementLoss(QNetConfig(backbone="resnet18", mode="fast", num_rotations=R))
    with pytest.raises(ValueError, match="must be a TensorDictModule"):
        RearrangementLoss(nn.Linear(2, 2))
    table, td = batch()
    loss, _ = table_loss(table)
    assert sorted(loss(td).keys()) == sorted(loss.out_keys)


def test_one_learning_step_equals_the_reference_computed_before_the_speed_ups():
    """The training speed-ups change no loss: one learning step (train mode, executed-only, a PUSH, a
    GRASP and a PLACE) on the fixed batch of tests/data/make_reference_q.py gives the loss terms and
    trunk gradient norm committed from commit d21f05a, within float tolerance."""
    import sys
    from pathlib import Path

    data = Path(__file__).parent / "data"
    sys.path.insert(0, str(data))
    try:
        import make_reference_q as reference
    finally:
        sys.path.remove(str(data))
    expected = torch.load(data / "reference_q.pt", weights_only=True)["loss"]
    got = reference.reference_loss()
    assert set(got) == set(expected)
    assert all(float(expected[k]) > 0 for k in ("loss_push", "loss_grasp", "loss_place"))  # every term is live
    for key, value in expected.items():
        torch.testing.assert_close(got[key], value, rtol=1e-4, atol=1e-6)
