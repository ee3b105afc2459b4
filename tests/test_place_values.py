"""A PLACE that learns (rearrange.modules.place_values): the PLACE loss moves the PLACE argmax."""

import torch

from rearrange.envs.actions import Primitive, encode_action
from rearrange.modules import QNetConfig, RearrangeQNet
from rearrange.modules.config import PLACE_VALUES
from rearrange.modules.place_values import PLACE_VALUE_PARTS, LearnedResidual
from rearrange.objectives.loss import RearrangementLoss
from rearrange.testing import random_observation

SIZE, R = 64, 4


def network(place_value: str) -> RearrangeQNet:
    torch.manual_seed(0)
    eq4 = dict(features="pixels", value=place_value)
    return RearrangeQNet(QNetConfig(backbone="resnet18", num_rotations=R, mode="fast", feature_stride=8, eq4=eq4))


def holding_observation():
    return random_observation(1, SIZE, holding=True, generator=torch.Generator().manual_seed(4))


def place_map(net, td) -> torch.Tensor:
    with torch.no_grad():
        return net.eval()(td.clone())["action_value"][0, Primitive.PLACE]  # [R, H, W]


def test_every_config_name_has_a_part():
    assert tuple(PLACE_VALUE_PARTS) == PLACE_VALUES


def test_a_learned_place_value_starts_as_eq4():
    td = holding_observation()
    torch.testing.assert_close(place_map(network("learned"), td), place_map(network("eq4"), td))


def rewarded_place_elsewhere(place_value: str):
    """60 loss updates on two PLACEs: one far from Eq. 4's best, rewarded, and Eq. 4's best, not.
    -> (the PLACE map before, after, the rewarded (k, i, j), Eq. 4's best (k, i, j))."""
    net, td = network(place_value), holding_observation()
    before = place_map(net, td)
    k0, i0, j0 = (int(v) for v in torch.unravel_index(before.flatten().argmax(), before.shape))
    # a PLACE far from Eq. 4's best, at the rotation and pixel where Eq. 4 values it least
    far = before.clone()
    far[:, max(0, i0 - 16) : i0 + 16, max(0, j0 - 16) : j0 + 16] = float("inf")
    kt, it, jt = (int(v) for v in torch.unravel_index(far.flatten().argmin(), far.shape))
    batch = td.expand(2).clone()
    batch["action"] = torch.tensor(
        [int(encode_action(Primitive.PLACE, k, i, j, R, SIZE, SIZE)) for k, i, j in ((kt, it, jt), (k0, i0, j0))]
    )
    batch["next"] = random_observation(2, SIZE, generator=torch.Generator().manual_seed(5))
    batch["next", "reward"] = torch.tensor([[1.0], [0.0]])  # the Eq. 1 reward of each PLACE
    batch["next", "done"] = batch["next", "terminated"] = torch.ones(2, 1, dtype=torch.bool)
    loss = RearrangementLoss(net)
    optimizer = torch.optim.Adam(net.parameters(), lr=0.02)
    net.train()
    for _ in range(60):
        optimizer.zero_grad()
        loss(batch.clone())["loss"].backward()
        optimizer.step()
    return before, place_map(net, td), (kt, it, jt), (k0, i0, j0)


def correlation(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.corrcoef(torch.stack([a.flatten(), b.flatten()]))[0, 1])


def test_the_place_argmax_moves_after_a_few_updates_on_a_rewarded_place_elsewhere():
    before, after, rewarded, best = rewarded_place_elsewhere("learned")
    assert after[rewarded] > after[best] + 0.5  # the rewarded PLACE now outranks Eq. 4's best
    _, row, col = (int(v) for v in torch.unravel_index(after.flatten().argmax(), after.shape))
    assert abs(row - best[1]) + abs(col - best[2]) > 8  # the argmax left Eq. 4's best
    assert abs(correlation(before, after)) < 0.99  # a new map, not Eq. 4 rescaled
    # the paper's value is Eq. 4 under an affine map: the same updates can only rescale or invert it
    before, after, _, _ = rewarded_place_elsewhere("eq4")
    assert abs(correlation(before, after)) > 0.9999


def test_the_learned_term_has_no_per_pixel_parameters():
    # a shifted input gives a shifted output
    torch.manual_seed(0)
    part = LearnedResidual()
    for p in part.parameters():
        torch.nn.init.normal_(p)
    similarity, occupancy = torch.rand(1, R, 32, 32), torch.rand(1, R, 32, 32)
    depth, goal = 0.05 * torch.rand(1, 1, 32, 32), 0.05 * torch.rand(1, 1, 32, 32)
    out = part(similarity, occupancy, depth, goal)
    shifted = part(*(torch.roll(x, (3, -5), dims=(-2, -1)) for x in (similarity, occupancy, depth, goal)))
    torch.testing.assert_close(shifted, torch.roll(out, (3, -5), dims=(-2, -1)))
    assert out.std() > 0  # not a constant
