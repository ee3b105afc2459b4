"""Training from several simulator processes (``rearrange.training.collection``): the workers act
with the learner's weights after a sync, a two-worker run survives SIGKILL and resumes with nothing
lost before its checkpoint, and the same runs on Ray actors."""

import csv
import os
import subprocess

import psutil
import pytest
import torch
from _runs import CPU_YAML, ROOT, SMALL, resume_keeps_the_checkpoint, stored_transitions, train_cmd, train_then_sigkill

from rearrange.envs.torchrl_env import OBSERVATION_KEYS
from rearrange.modules import add_exploration
from rearrange.training import load_config
from rearrange.training.checkpoint import CheckpointManager
from rearrange.training.collection import ParallelCollection, worker_seeds
from rearrange.training.trainer import build_actor, build_qnet


def test_worker_seeds_are_apart_and_new_after_a_resume():
    assert worker_seeds(1_000_000, 2, 0) == [1_000_000, 1_005_000]
    # after 37 finished episodes no worker can start on a scenario it may already have played
    assert worker_seeds(1_000_000, 2, 37) == [1_000_037, 1_005_037]
    assert len(set(worker_seeds(0, 4, 0))) == 4


@pytest.mark.parametrize(
    "override, message",
    [
        ("collection.workers=0", "collection.workers=0 must be >= 1"),
        ("collection.sync_every=0", "collection.sync_every=0 must be >= 1"),
        ("collection.backend=threads", "collection.backend='threads' is not allowed"),
        ("collection.ray_address=127.0.0.1:1", "only read with collection.backend='ray'"),
    ],
)
def test_bad_collection_settings_are_refused(override, message):
    with pytest.raises(ValueError, match=message):
        load_config(CPU_YAML, SMALL + [override])


def test_the_workers_act_with_the_learners_weights_after_a_sync():
    cfg = load_config(CPU_YAML, SMALL + ["device=cpu"])
    qnet = build_qnet(cfg.model, torch.device("cpu"))
    actor = build_actor(cfg, qnet, torch.device("cpu"))
    policy = add_exploration(actor, 1.0, 1.0, 10)  # the workers start acting at random
    qnet.eval()
    collection = ParallelCollection(policy, [cfg.env_config(7)], transitions=100, backend="process")
    transitions = iter(collection)

    def learners_choice(transition) -> int:
        with torch.no_grad():
            return int(actor(transition.select(*OBSERVATION_KEYS).clone())["action"])

    try:
        before = [next(transitions)[1] for _ in range(4)]
        assert any(int(t["action"]) != learners_choice(t) for t in before)
        with torch.no_grad():  # new weights and a greedy epsilon, on the learner only
            for p in qnet.parameters():
                p.add_(0.05 * torch.randn_like(p))
            policy[-1].eps.fill_(0.0)
        collection.sync_weights()
        for _ in range(2):  # transitions that were in flight before the sync
            next(transitions)
        after = [next(transitions)[1] for _ in range(3)]
        assert [int(t["action"]) for t in after] == [learners_choice(t) for t in after]
    finally:
        collection.close()


def test_two_workers_survive_sigkill_and_resume(tmp_path):
    run = tmp_path / "run"
    overrides = (
        "iterations=30",
        "checkpoint_every=10",
        "keep_checkpoints=10",
        "collection.workers=2",
        "collection.sync_every=5",
    )
    workers = train_then_sigkill(run, "iter_0000010", *overrides)
    assert len(workers) >= 2  # the simulators run in processes of their own
    _, alive = psutil.wait_procs(workers, timeout=60)
    assert not alive, "the workers outlived the killed trainer"
    final = resume_keeps_the_checkpoint(run, tmp_path, 30)  # one gradient step per collected transition
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    assert [int(r["iteration"]) for r in rows] == list(range(1, 31))
    assert float(rows[-1]["epsilon"]) < float(rows[0]["epsilon"])  # the schedule went on across the kill
    state = CheckpointManager.load_state(final)
    assert state["env"] is None and state["config"]["collection"]["workers"] == 2


def test_two_workers_on_a_ray_head(ray_head, tmp_path):
    run = tmp_path / "ray_run"
    result = subprocess.run(
        train_cmd(
            run,
            "iterations=8",
            "checkpoint_every=8",
            "collection.workers=2",
            "collection.backend=ray",
            f"collection.ray_address={ray_head}",
        ),
        cwd=ROOT,
        env=dict(os.environ, WANDB_MODE="offline"),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert len(stored_transitions(CheckpointManager(run).latest(), tmp_path / "scratch")) == 8
