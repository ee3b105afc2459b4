"""Checkpoints that survive SIGKILL: written to a temporary directory, verified, then renamed.

A checkpoint is a directory ``checkpoints/iter_000200/`` holding ``state.pt`` (model, optimizer,
RNG states, counters, config), ``replay/`` (the replay buffer's storage, sampler and writer, via
TorchRL's ``dumps``) and ``manifest.json`` with the SHA-256 of every file, written last. A directory
without a manifest or whose hashes do not match is *corrupted*: ``latest`` says so, and falls back to
the previous good checkpoint.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path

import torch

log = logging.getLogger(__name__)
PREFIX = "iter_"


class CheckpointError(RuntimeError):
    pass


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name != "manifest.json")


class CheckpointManager:
    def __init__(self, run_dir: str | Path, keep: int = 3):
        self.root = Path(run_dir) / "checkpoints"
        self.root.mkdir(parents=True, exist_ok=True)
        self.keep = keep

    def save(self, iteration: int, state: dict, replay_buffer=None) -> Path:
        final = self.root / f"{PREFIX}{iteration:07d}"
        tmp = self.root / f".tmp_{PREFIX}{iteration:07d}_{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        torch.save(state, tmp / "state.pt")
        if replay_buffer is not None:
            replay_buffer.dumps(tmp / "replay")
        manifest = {"iteration": iteration,
                    "files": {str(p.relative_to(tmp)): _sha256(p) for p in _files(tmp)}}
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1))
        for p in _files(tmp):  # make the data durable before the rename publishes it
            with open(p, "rb") as f:
                os.fsync(f.fileno())
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        self._prune()
        return final

    def _prune(self):
        for old in self.checkpoints()[:-self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        for stale in self.root.glob(f".tmp_{PREFIX}*"):  # left by a killed save
            shutil.rmtree(stale, ignore_errors=True)

    def checkpoints(self) -> list[Path]:
        return sorted(p for p in self.root.glob(f"{PREFIX}*") if p.is_dir())

    @staticmethod
    def verify(path: Path) -> None:
        """Raise CheckpointError naming what is wrong with checkpoint directory ``path``."""
        manifest_path = path / "manifest.json"
        if not manifest_path.is_file():
            raise CheckpointError(f"checkpoint {path} is incomplete: no manifest.json (the save was interrupted)")
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as err:
            raise CheckpointError(f"checkpoint {path}: manifest.json is corrupted ({err})") from err
        for rel, digest in manifest["files"].items():
            f = path / rel
            if not f.is_file():
                raise CheckpointError(f"checkpoint {path} is missing {rel}")
            if _sha256(f) != digest:
                raise CheckpointError(f"checkpoint {path}: {rel} is corrupted (SHA-256 mismatch)")

    def latest(self) -> Path | None:
        """The newest checkpoint that verifies; corrupted ones are reported and skipped."""
        for path in reversed(self.checkpoints()):
            try:
                self.verify(path)
                return path
            except CheckpointError as err:
                log.warning("%s; falling back to the previous checkpoint", err)
                print(f"warning: {err}; falling back to the previous checkpoint")
        return None

    @staticmethod
    def load_state(path: Path, map_location="cpu") -> dict:
        CheckpointManager.verify(path)
        return torch.load(path / "state.pt", map_location=map_location, weights_only=False)
