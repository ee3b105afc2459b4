"""Reference Q maps of the Q network on fixed inputs, for ``tests/test_modules_qnet.py``'s equality test.

The committed ``reference_q.pt`` was written by this script at commit d21f05a (before the decision was
sped up), from a checkout of that commit:

    PYTHONPATH=<checkout of d21f05a> python tests/data/make_reference_q.py --out tests/data/reference_q.pt

It uses only the public API that both versions share (``QNetConfig``, ``RearrangeQNetwork``), fills
every weight and buffer from a seeded generator keyed by its name (so that the network is the same
whatever order a version builds its modules in), and draws the inputs from a seeded generator too.
``reference_inputs`` and ``fill_weights`` are imported by the test, so the test builds exactly this.
Every other pixel is kept (``[..., ::2, ::2]`` of the [2, 3, R, 64, 64] maps), to keep the file small.
"""

from __future__ import annotations

import argparse
import math

import torch

SIZE = 64  # heightmap side (px)
ROTATIONS = 8
CONFIGS = {  # mode -> QNetConfig fields (resnet18 at stride 8, as experiments/cpu.yaml)
    "fast": dict(backbone="resnet18", feature_stride=8, num_rotations=ROTATIONS, mode="fast", fast_frames=4),
    "faithful": dict(backbone="resnet18", feature_stride=8, num_rotations=ROTATIONS, mode="faithful"),
}


def reference_inputs(seed: int = 0, batch: int = 2) -> dict[str, torch.Tensor]:
    """Current, goal and pre-grasp heightmaps of a few boxes on a table, and grasp pixels."""
    g = torch.Generator().manual_seed(seed)
    maps = {}
    for name in ("", "goal_", "grasp_"):
        color = torch.full((batch, 3, SIZE, SIZE), 0.2)
        depth = torch.zeros(batch, 1, SIZE, SIZE)
        for n in range(batch):
            for _ in range(4):
                top, left = torch.randint(4, SIZE - 14, (2,), generator=g).tolist()
                side = int(torch.randint(6, 10, (1,), generator=g))
                color[n, :, top : top + side, left : left + side] = torch.rand(3, 1, 1, generator=g)
                depth[n, :, top : top + side, left : left + side] = 0.01 + 0.05 * torch.rand(1, generator=g)
        maps[name + "color"], maps[name + "depth"] = color, depth
    maps["grasp_pixel"] = torch.tensor([[0, 20, 30], [3, 40, 24], [1, 33, 33]])[:batch]
    return maps


# module names as the fixtures were made with them (the feature sources became parts later)
FIXTURE_NAMES = {"eq4_features.extractor.": "place_trunks.", "eq3_similarity.extractor.": "similarity_features."}


def fixture_name(name: str) -> str:
    for new, old in FIXTURE_NAMES.items():
        if name.startswith(new):
            return old + name[len(new) :]
    return name


def fill_weights(network: torch.nn.Module, seed: int = 0) -> None:
    """Every parameter and buffer from a generator seeded by (seed, its name as the fixtures knew it)."""
    with torch.no_grad():
        named = [(fixture_name(n), t) for n, t in list(network.named_parameters()) + list(network.named_buffers())]
        for name, tensor in sorted(named, key=lambda item: item[0]):
            if not tensor.is_floating_point():
                continue
            g = torch.Generator().manual_seed(seed * 1_000_003 + sum(ord(c) * (i + 1) for i, c in enumerate(name)))
            noise = torch.randn(tensor.shape, generator=g)
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "running_var":
                tensor.copy_(1.0 + 0.1 * noise.abs())
            elif leaf in ("running_mean", "bias"):
                tensor.copy_(0.1 * noise)
            elif tensor.dim() <= 1:  # BatchNorm weights, PLACE's scale
                tensor.copy_(1.0 + 0.1 * noise)
            else:  # convolutions: He initialisation
                tensor.copy_(noise * math.sqrt(2.0 / tensor[0].numel()))


def reference_q(mode: str) -> torch.Tensor:
    from rearrange.modules.config import QNetConfig
    from rearrange.modules.qnet import RearrangeQNetwork

    network = RearrangeQNetwork(QNetConfig(**CONFIGS[mode])).eval()
    fill_weights(network)
    return q_maps_of(network, reference_inputs())


def q_maps_of(network, x: dict[str, torch.Tensor]) -> torch.Tensor:
    """The network's Q maps on the inputs of ``reference_inputs``, without gradient."""
    with torch.no_grad():
        return network(
            x["color"],
            x["depth"],
            x["goal_color"],
            x["goal_depth"],
            x["grasp_color"],
            x["grasp_depth"],
            x["grasp_pixel"],
        )


LOSS_ACTIONS = [(0, 3, 20, 30), (1, 5, 40, 24), (2, 2, 30, 36)]  # (primitive, rotation, row, col)
LOSS_REWARDS = [0.5, 1.0, 0.05]


def reference_batch():
    """A [3] TensorDict transition batch on ``reference_inputs``: a PUSH, a GRASP and a PLACE, rewarded."""
    from tensordict import TensorDict

    from rearrange.envs.actions import encode_action

    x = reference_inputs(batch=3)
    td = {f"{k}_heightmap" if k != "grasp_pixel" else k: v for k, v in x.items()}
    td["action"] = torch.tensor([encode_action(*a, ROTATIONS, SIZE, SIZE) for a in LOSS_ACTIONS])
    td["next"] = {
        "reward": torch.tensor(LOSS_REWARDS).unsqueeze(-1),
        "done": torch.zeros(3, 1, dtype=torch.bool),
        "terminated": torch.zeros(3, 1, dtype=torch.bool),
    }
    return TensorDict(td, [3])


def reference_loss() -> dict[str, torch.Tensor]:
    """The loss terms of one learning step (fast mode, train mode, executed-only) on ``reference_batch``,
    and the gradient norm of the shared trunks: what a training iteration computes."""
    from rearrange.modules.config import QNetConfig
    from rearrange.modules.qnet_module import RearrangeQNet
    from rearrange.objectives import RearrangementLoss

    network = RearrangeQNet(QNetConfig(**CONFIGS["fast"]))
    fill_weights(network)
    loss = RearrangementLoss(network)
    network.train()
    losses = loss(reference_batch())
    losses["loss"].backward()
    trunk = [p.grad for name, p in network.named_parameters() if ".features." in f".{name}" and p.grad is not None]
    out = {k: v.detach() for k, v in losses.items() if k.startswith("loss")}
    out["trunk_grad_norm"] = torch.linalg.vector_norm(torch.stack([g.norm() for g in trunk]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    reference = {mode: reference_q(mode)[..., ::2, ::2].contiguous() for mode in CONFIGS}
    reference["loss"] = reference_loss()
    torch.save(reference, args.out)


if __name__ == "__main__":
    main()
