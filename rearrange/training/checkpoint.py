"""Checkpoints that survive SIGKILL and load without running code.

A checkpoint is a directory ``checkpoints/iter_000200/`` holding

- ``state.pt``: model, optimizer, RNG states, counters, the env's episode and the config, as
  tensors and plain Python containers only (numpy arrays become tensors, tagged, see
  ``to_storable``);
- ``replay/``: the replay buffer (``rearrange.training.replay.save_replay``: its transitions as a
  tensor file, TorchRL's sampler and writer state as JSON and raw arrays);
- ``manifest.json``, written last: the format version and the SHA-256 of every file.

Everything is written to a temporary directory, made durable and then renamed, so a killed save
leaves no half checkpoint. A directory without a manifest, or whose hashes do not match, is
*corrupted*: ``latest`` says so and falls back to the previous good checkpoint.

Loading runs no code: every ``.pt`` file is read with ``torch.load(weights_only=True)``, whose
unpickler only rebuilds tensors and plain containers and refuses anything else, and nothing is
unpickled otherwise. Checkpoints of format 1 (written before this format, with pickled objects
inside) load only with ``trust=True`` (the CLI's ``--trust-checkpoint``): do that only for runs you
made yourself.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import torch

log = logging.getLogger(__name__)
PREFIX = "iter_"
FORMAT = 2  # 1: pickled state and TorchRL's replay dump (before safe loading); 2: tensors and JSON only
_NDARRAY = "__ndarray__"
# format 1 pickled numpy arrays inside state.pt: allow exactly what rebuilds an array (no callables)
_FORMAT1_GLOBALS = [
    np.dtype,
    np.ndarray,
    np._core.multiarray._reconstruct,
    np._core.multiarray.scalar,
    *(type(np.dtype(c)) for c in "?bhilqBHILQefdgFDGUS"),
]


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: incomplete, corrupted, unsafe or of an unknown format."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name != "manifest.json")


def to_storable(obj):
    """``obj`` with every numpy array as ``{"__ndarray__": tensor}`` and numpy scalars as Python
    numbers, so that ``torch.load(weights_only=True)`` can read it back."""
    if isinstance(obj, np.ndarray):
        return {_NDARRAY: torch.from_numpy(np.ascontiguousarray(obj)).clone()}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {k: to_storable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_storable(v) for v in obj)
    return obj


def from_storable(obj):
    """Inverse of ``to_storable``."""
    if isinstance(obj, dict):
        if set(obj) == {_NDARRAY}:
            return obj[_NDARRAY].numpy()
        return {k: from_storable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(from_storable(v) for v in obj)
    return obj


def save_tensors(obj, path: Path) -> None:
    torch.save(to_storable(obj), path)


def load_tensors(path: Path, map_location="cpu"):
    """Read a file of tensors and plain containers; refuse (naming the file) anything else."""
    try:
        return from_storable(torch.load(path, map_location=map_location, weights_only=True))
    except (pickle.UnpicklingError, RuntimeError, EOFError, AttributeError, TypeError) as err:
        raise CheckpointError(
            f"{path} holds more than tensors and plain data (it could run code when loaded), or is not a "
            f"checkpoint file: refused. ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
        ) from None


class CheckpointManager:
    def __init__(self, run_dir: str | Path, keep: int = 3):
        self.root = Path(run_dir) / "checkpoints"
        self.keep = keep

    def save(self, iteration: int, state: dict, replay_buffer=None) -> Path:
        from .replay import save_replay

        self.root.mkdir(parents=True, exist_ok=True)
        final = self.root / f"{PREFIX}{iteration:07d}"
        tmp = self.root / f".tmp_{PREFIX}{iteration:07d}_{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        save_tensors(state, tmp / "state.pt")
        if replay_buffer is not None:
            save_replay(replay_buffer, tmp / "replay")
        manifest = {
            "format": FORMAT,
            "iteration": iteration,
            "files": {str(p.relative_to(tmp)): _sha256(p) for p in _files(tmp)},
        }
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
        for old in self.checkpoints()[: -self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        for stale in self.root.glob(f".tmp_{PREFIX}*"):  # left by a killed save
            shutil.rmtree(stale, ignore_errors=True)

    def checkpoints(self) -> list[Path]:
        if not self.root.is_dir():
            return []
        return sorted(p for p in self.root.glob(f"{PREFIX}*") if p.is_dir())

    @staticmethod
    def manifest(path: Path) -> dict:
        """The verified manifest of checkpoint directory ``path``; CheckpointError names what is wrong."""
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
        return manifest

    @classmethod
    def verify(cls, path: Path) -> None:
        """Raise CheckpointError naming what is wrong with checkpoint directory ``path``."""
        cls.manifest(path)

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
    def load_state(path: Path, map_location="cpu", trust: bool = False) -> dict:
        """The ``state.pt`` of a verified checkpoint. Format-1 checkpoints need ``trust=True``."""
        version = CheckpointManager.manifest(path).get("format", 1)
        if version == FORMAT:
            return load_tensors(path / "state.pt", map_location)
        if version == 1:
            if not trust:
                raise CheckpointError(
                    f"checkpoint {path} was written by an earlier version of rearrange (format 1), whose files "
                    f"are pickles that can run code when loaded: load it only if you made it yourself, with "
                    f"--trust-checkpoint (Python: trust=True); its next save is in the safe format {FORMAT}"
                )
            with torch.serialization.safe_globals(_FORMAT1_GLOBALS):  # numpy arrays, still no code
                return load_tensors(path / "state.pt", map_location)
        raise CheckpointError(
            f"checkpoint {path} has format {version!r}; this version of rearrange reads formats 1 and {FORMAT}"
        )

    @staticmethod
    def load_replay(path: Path, replay_buffer, trust: bool = False) -> None:
        from .replay import load_replay

        if CheckpointManager.manifest(path).get("format", 1) == 1:
            if not trust:
                raise CheckpointError(f"checkpoint {path}: format 1 replay buffers are pickled; see load_state")
            _load_format1_replay(replay_buffer, path / "replay")
            return
        load_replay(replay_buffer, path / "replay")


def _load_format1_replay(buffer, path: Path) -> None:
    """TorchRL's own replay dump, read without its pickles: the storage's memory-mapped tensors
    (``allow_pickle=False``), the sampler's and writer's JSON; ``prefetch.pkl`` is never opened."""
    from tensordict import TensorDict

    try:
        data = TensorDict.load_memmap(path / "storage")  # allow_pickle defaults to False
    except Exception as err:  # noqa: BLE001  (whatever TensorDict raises, name the file)
        raise CheckpointError(f"{path / 'storage'}: cannot be read without unpickling ({err})") from None
    length = json.loads((path / "storage" / "storage_metadata.json").read_text())["len"]
    if length:
        buffer.extend(data[:length].clone())
    buffer.sampler.loads(path / "sampler")
    buffer.writer.loads(path / "writer")
