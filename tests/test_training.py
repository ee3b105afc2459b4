"""Training end to end on the CPU: smoke run, checkpoints, exact resume, SIGKILL, corruption."""

import csv
import math

import pytest
import torch
from _runs import CPU_YAML, SMALL, resume_keeps_the_checkpoint, train_then_sigkill

from rearrange.training import Trainer, load_config
from rearrange.training.checkpoint import CheckpointManager


def _storage(trainer):
    return trainer.replay.storage[: len(trainer.replay)]


def test_cpu_yaml_200_iterations_smoke(tmp_path):
    run = tmp_path / "run"
    cfg = load_config(CPU_YAML, ["iterations=200", "checkpoint_every=100", "logging.image_every=100"])
    trainer = Trainer(cfg, run)
    trainer.run()
    trainer.close()

    rows = list(csv.DictReader(open(run / "metrics.csv")))
    assert int(rows[-1]["iteration"]) == 200
    for row in rows:
        for key in ("loss", "loss_push", "loss_grasp", "loss_place"):
            assert math.isfinite(float(row[key]))
        assert float(row["rss_mb"]) > 100
    assert [p.name for p in CheckpointManager(run).checkpoints()] == ["iter_0000100", "iter_0000200"]
    assert list((run / "images").glob("q_maps_*.png"))
    assert any((run / "wandb").iterdir())  # offline wandb run files


def test_resume_is_exact_against_an_uninterrupted_run(tmp_path):
    """Stop at a checkpoint, resume in a new Trainer: parameters, optimizer state, the losses and
    the actions after the resume equal those of one uninterrupted run of the same seed."""

    def config(iterations):
        # with the actor's skip rule on, the env's record of tried actions must survive the resume too,
        # with hindsight GRASPs the episode's earlier scenes, with hindsight PLACEs where the held object
        # lay before its GRASP (the copies in the replay are compared), and a PLACE value that learns
        overrides = [f"iterations={iterations}", "checkpoint_every=4", "policy.skips.tried_radius=0.02"]
        overrides += ["replay.hindsight_grasps=2", "replay.hindsight_places=true", "model.eq4.value=learned"]
        return load_config(CPU_YAML, SMALL + overrides)

    whole = Trainer(config(10), tmp_path / "whole")
    whole.run()
    first = Trainer(config(4), tmp_path / "split")
    first.run()
    first.close()
    second = Trainer(config(10), tmp_path / "split", resume=True)
    assert second.iteration == 4
    second.run()
    for name, value in whole.qnet.state_dict().items():
        assert torch.equal(value, second.qnet.state_dict()[name]), name
    a, b = whole.optimizer.state_dict(), second.optimizer.state_dict()
    assert a["param_groups"] == b["param_groups"]
    for index, moments in a["state"].items():
        for key, value in moments.items():
            assert torch.equal(value, b["state"][index][key]), (index, key)
    losses = [
        [float(r["loss"]) for r in csv.DictReader(open(tmp_path / run / "metrics.csv"))] for run in ("whole", "split")
    ]
    assert losses[0] == losses[1] and len(losses[0]) == 10  # iterations 5-10 ran after the resume
    assert len(whole.replay) > 10  # hindsight copies beside the 10 transitions
    assert torch.equal(_storage(whole)["action"], _storage(second)["action"])  # every action, 1-10
    assert (_storage(whole) == _storage(second)).all()
    whole.close()
    second.close()


def test_sigkill_then_resume_loses_nothing_before_the_checkpoint(tmp_path):
    run = tmp_path / "run"
    train_then_sigkill(run, "iter_0000020", "iterations=60", "checkpoint_every=10", "keep_checkpoints=10")
    resume_keeps_the_checkpoint(run, tmp_path, 60)
    rows = [int(r["iteration"]) for r in csv.DictReader(open(run / "metrics.csv"))]
    assert rows == sorted(set(rows)) and rows[-1] == 60  # no duplicated rows from the killed run


def test_corrupted_checkpoint_is_detected_and_the_previous_one_used(tmp_path, capsys):
    run = tmp_path / "run"
    trainer = Trainer(load_config(CPU_YAML, SMALL + ["iterations=4", "checkpoint_every=2"]), run)
    trainer.run()
    trainer.close()
    manager = CheckpointManager(run)
    newest = manager.checkpoints()[-1]
    state = newest / "state.pt"
    state.write_bytes(state.read_bytes()[: state.stat().st_size // 2])  # truncated, as by a full disk
    with pytest.raises(Exception, match="corrupted"):
        CheckpointManager.verify(newest)
    assert manager.latest().name == "iter_0000002"
    assert "iter_0000004: state.pt is corrupted" in capsys.readouterr().out
    resumed = Trainer(load_config(CPU_YAML, SMALL + ["iterations=4", "checkpoint_every=2"]), run, resume=True)
    assert resumed.iteration == 2
    resumed.close()


def test_importance_weights_of_prioritized_replays_reach_the_loss(tmp_path):
    """The replayed samples of a learning step carry TorchRL's importance weights (replay.beta), the
    newest transition weight 1, and the weights change the gradient."""
    trainer = Trainer(
        load_config(
            CPU_YAML, SMALL + ["iterations=6", "checkpoint_every=100", "replay.batch_size=3", "replay.beta=1.0"]
        ),
        tmp_path / "run",
    )
    batches = []
    trainer.loss.register_forward_pre_hook(lambda module, args: batches.append(args[0].clone()))
    trainer.run()
    batch = batches[-1]
    weights = batch["priority_weight"].reshape(-1)
    assert weights[0] == 1.0 and len(weights) == 3
    assert ((weights[1:] > 0) & (weights[1:] <= 1)).all() and (weights[1:] < 1).any()  # unequal priorities

    def gradient(b):
        trainer.qnet.zero_grad(set_to_none=True)
        trainer.loss(b.clone())["loss"].backward()
        return torch.cat([p.grad.flatten() for p in trainer.qnet.parameters() if p.grad is not None])

    unweighted = batch.clone()
    unweighted["priority_weight"] = torch.ones_like(unweighted["priority_weight"])
    assert not torch.allclose(gradient(batch), gradient(unweighted))
    trainer.close()
