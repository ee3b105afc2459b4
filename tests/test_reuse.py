"""The modules compose in a DQN-style loop on random TensorDicts, and docs/reuse.md runs as written."""

import re
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer
from torchrl.objectives import SoftUpdate, ValueEstimators

from rearrange.envs.actions import decode_action
from rearrange.modules import RearrangeActor, RearrangeQNet, action_spec, add_exploration
from rearrange.objectives import RearrangementLoss
from rearrange.testing import random_observation

R, SIZE = 4, 64  # not 32: the train-mode loss needs > 1 value per BatchNorm channel (1 x 1 maps at 32)


def collect(policy, steps, generator):
    """Act on random observations and pair each with a random next observation and reward."""
    td = random_observation(steps, SIZE, generator=generator)
    with torch.no_grad():
        policy(td)
    td["next"] = random_observation(steps, SIZE, generator=generator)
    td["next", "reward"] = torch.rand(steps, 1, generator=generator)
    td["next", "done"] = torch.zeros(steps, 1, dtype=torch.bool)
    td["next", "terminated"] = torch.zeros(steps, 1, dtype=torch.bool)
    return td.exclude("action_value", "masked_action_value", "action_mask", "chosen_action_value")


def largest_difference(params, other) -> float:
    return max(
        (a.float() - b.float()).abs().max().item() for a, b in zip(params.values(True, True), other.values(True, True))
    )


def test_dqn_style_training_with_prioritized_replay_and_soft_updates():
    torch.manual_seed(0)
    np.random.seed(0)  # TorchRL's prioritized sampler draws with np.random: seeded, the test is deterministic
    generator = torch.Generator().manual_seed(0)
    qnet = RearrangeQNet(backbone="resnet18", mode="fast", num_rotations=R, fast_frames=1)  # small and quick
    policy = add_exploration(RearrangeActor(qnet, action_spec(R, SIZE, SIZE)), eps_init=0.5, eps_end=0.1)
    loss = RearrangementLoss(qnet, delay_value=True, symmetric_grasp=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.5)
    target_update = SoftUpdate(loss, eps=0.9)
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-3)
    buffer = TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=LazyTensorStorage(64), batch_size=4)

    qnet.eval()
    data = collect(policy, 8, generator)
    legal = data["primitive_mask"].gather(-1, decode_action(data["action"], R, SIZE, SIZE).primitive.unsqueeze(-1))
    assert legal.all()
    buffer.extend(data)
    assert torch.unique(buffer.sample(return_info=True)[1]["priority_weight"]).numel() == 1  # all equal at first

    qnet.train()
    fixed = data[:4].clone()
    first = loss(fixed.clone())["loss"].item()
    target_before = loss.target_value_network_params.clone()
    for _ in range(3):
        sample = buffer.sample()
        losses = loss(sample)
        assert {"loss_push", "loss_grasp", "loss_place"} <= set(losses.keys())
        optimizer.zero_grad()
        losses["loss"].backward()
        optimizer.step()
        buffer.update_tensordict_priority(sample)
        target_update.step()
        policy[-1].step()
        assert sample["td_error"].shape == (4,) and (sample["td_error"] >= 0).all()
    for _ in range(20):  # fit the fixed batch itself: its loss must go down
        losses = loss(fixed.clone())
        optimizer.zero_grad()
        losses["loss"].backward()
        optimizer.step()
        target_update.step()
    final = loss(fixed.clone())["loss"].item()
    assert final < 0.5 * first, (first, final)
    weights = buffer.sample(return_info=True)[1]["priority_weight"]
    assert torch.unique(weights).numel() > 1  # the priorities now follow the TD errors
    assert largest_difference(loss.target_value_network_params, target_before) > 0  # the target follows...
    assert largest_difference(loss.target_value_network_params, loss.value_network_params.data) > 0  # slowly


def test_docs_reuse_page_runs_as_written():
    page = Path(__file__).resolve().parents[1] / "docs" / "reuse.md"
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    assert len(blocks) >= 4
    namespace = {}
    exec(compile("\n".join(blocks), str(page), "exec"), namespace)  # noqa: S102 - our own documentation


def test_the_fake_data_helpers_moved_to_rearrange_testing_with_deprecated_aliases():
    import rearrange.modules
    import rearrange.testing

    assert "random_observation" not in rearrange.modules.__all__
    with pytest.warns(DeprecationWarning, match="moved to rearrange.testing.random_transition"):
        moved = rearrange.modules.random_transition
    assert moved is rearrange.testing.random_transition
    with pytest.raises(AttributeError, match="no attribute 'random_blob'"):
        getattr(rearrange.modules, "random_blob")  # noqa: B009


def test_the_package_lists_its_subpackages_and_imports_them_on_first_use():
    import subprocess
    import sys

    import rearrange

    light = "import rearrange, sys; print(sorted({'torch', 'torchrl', 'mani_skill'} & set(sys.modules)))"
    root = Path(__file__).resolve().parents[1]  # this checkout's package, not an installed one
    loaded = subprocess.run([sys.executable, "-c", light], cwd=root, capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"  # import rearrange alone stays light
    for name in rearrange.__all__:
        module = getattr(rearrange, name)
        for public in getattr(module, "__all__", ()):  # every lazily listed name resolves
            assert getattr(module, public) is not None, f"rearrange.{name}.{public}"
    for name in rearrange.__all__:
        assert getattr(rearrange, name).__name__ == f"rearrange.{name}"
    with pytest.raises(AttributeError, match="no attribute 'simulator'"):
        getattr(rearrange, "simulator")  # noqa: B009


def test_the_cli_parses_and_starts_evaluation_workers_without_importing_torch_or_the_simulator():
    """The parser (so a bad argument is answered at once) and what a parallel evaluation's main
    process needs before it starts the workers' server stay light."""
    import subprocess
    import sys

    light = (
        "import sys, rearrange.cli as cli, rearrange.evaluation.parallel, rearrange.policies.spec; cli.build_parser();"
        "print(sorted({'torch', 'torchrl', 'tensordict', 'mani_skill', 'sapien'} & set(sys.modules)))"
    )
    root = Path(__file__).resolve().parents[1]
    loaded = subprocess.run([sys.executable, "-c", light], cwd=root, capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"
