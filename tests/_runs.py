"""Shared by the training tests: the CPU config and the overrides that make a run cheap."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CPU_YAML = ROOT / "experiments" / "cpu.yaml"
# many iterations and checkpoints, not a good policy: shrink what costs time
SMALL = [
    "env.num_objects=2",
    "env.heightmap_pixels=64",
    "model.num_rotations=4",
    "model.fast_frames=1",
    "replay.batch_size=2",
    "logging.wandb=disabled",
    "logging.log_every=1",
]


def train_cmd(run, *overrides):
    """``rearrange train`` of the CPU config, made cheap, into ``run``: a command line."""
    return [sys.executable, "-m", "rearrange.cli", "train", "--config", str(CPU_YAML), "--run-dir", str(run)] + [
        *SMALL,
        *overrides,
    ]


def resume(run, timeout=900):
    """``rearrange train --resume run`` in a subprocess, to its end."""
    return subprocess.run(
        [sys.executable, "-m", "rearrange.cli", "train", "--resume", str(run)],
        cwd=ROOT,
        env=dict(os.environ, WANDB_MODE="offline"),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def stored_transitions(checkpoint, scratch):
    """The replay buffer's transitions in ``checkpoint``, read through a Trainer built in ``scratch``."""
    from rearrange.training import Trainer, load_config
    from rearrange.training.checkpoint import CheckpointManager

    trainer = Trainer(load_config(CPU_YAML, SMALL), scratch)
    try:
        CheckpointManager.load_replay(checkpoint, trainer.replay)
        return trainer.replay.storage[: len(trainer.replay)].clone()
    finally:
        trainer.close()


def train_then_sigkill(run, checkpoint: str, *overrides) -> list:
    """Start ``train_cmd(run, *overrides)``, SIGKILL it once checkpoint ``checkpoint`` (e.g.
    'iter_0000020') is complete; returns the processes it had started (psutil), for the caller to
    check."""
    import signal
    import time

    import psutil

    proc = subprocess.Popen(
        train_cmd(run, *overrides),
        cwd=ROOT,
        env=dict(os.environ, WANDB_MODE="offline"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 600
    while not (run / "checkpoints" / checkpoint / "manifest.json").exists():
        assert proc.poll() is None, f"training exited before its checkpoint {checkpoint}"
        assert time.time() < deadline
        time.sleep(0.5)
    children = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return children


def resume_keeps_the_checkpoint(run, scratch, iterations: int):
    """Resume a killed ``run`` to its end and check that it lost nothing before its newest
    checkpoint: one stored transition per iteration, the checkpoint's transitions first. Returns the
    final checkpoint's path."""
    from rearrange.training.checkpoint import CheckpointManager

    killed_at = CheckpointManager(run).latest()
    saved = stored_transitions(killed_at, scratch / "killed")
    resumed = resume(run)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resumed from {killed_at}" in resumed.stdout
    final = CheckpointManager(run).latest()
    assert final.name == f"iter_{iterations:07d}"
    after = stored_transitions(final, scratch / "final")
    assert len(after) == iterations
    assert (after[: len(saved)] == saved).all()  # every transition before the checkpoint
    return final
