"""The replay buffer: TorchRL's prioritized buffer over compactly stored transitions.

Saved by ``save_replay`` without pickles: the stored transitions as one tensor file (read back
with ``torch.load(weights_only=True)``), TorchRL's sampler (priority trees) and writer (cursor)
state as their own JSON and raw arrays. TorchRL's ``dumps`` would also write ``prefetch.pkl`` and
read its storage with ``allow_pickle=True``, which could run code from a file someone sent.

VPG-style experience replay: priorities are the TD errors the loss writes (``td_error``). Colour
heightmaps are stored as uint8 and height maps as float16 (about 4x less memory than float32);
``decompress`` restores float32 for the network.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer

COLOR_KEYS = ("color_heightmap", "goal_color_heightmap", "grasp_color_heightmap")
DEPTH_KEYS = ("depth_heightmap", "goal_depth_heightmap", "grasp_depth_heightmap")
OTHER_KEYS = ("grasp_pixel", "holding", "primitive_mask")
NEXT_KEYS = ("reward", "done", "terminated", "grasp_success", "push_success")


def compress_observation(td: TensorDictBase) -> dict:
    out = {k: (td[k].clamp(0, 1) * 255).round().to(torch.uint8) for k in COLOR_KEYS}
    out.update({k: td[k].to(torch.float16) for k in DEPTH_KEYS})
    out.update({k: td[k] for k in OTHER_KEYS})
    return out


def compress(transition: TensorDictBase, with_next_observation: bool) -> TensorDict:
    """One transition (observation, ``action``, ``next`` outcome) -> its stored form."""
    nxt = transition["next"]
    next_part = {k: nxt[k] for k in NEXT_KEYS}
    if with_next_observation:  # only a discounted (TD(0)) target needs s'
        next_part.update(compress_observation(nxt))
    data = {**compress_observation(transition), "action": transition["action"], "next": next_part}
    return TensorDict(data, batch_size=transition.batch_size).cpu()


def _decompress_obs(td: TensorDictBase) -> None:
    for k in COLOR_KEYS:
        if k in td.keys():
            td[k] = td[k].to(torch.float32) / 255.0
    for k in DEPTH_KEYS:
        if k in td.keys():
            td[k] = td[k].to(torch.float32)


def decompress(stored: TensorDictBase) -> TensorDictBase:
    td = stored.clone()
    _decompress_obs(td)
    _decompress_obs(td["next"])
    return td


def make_replay_buffer(capacity: int, alpha: float, beta: float) -> TensorDictPrioritizedReplayBuffer:
    return TensorDictPrioritizedReplayBuffer(
        alpha=alpha, beta=beta, storage=LazyTensorStorage(capacity), priority_key="td_error"
    )


def save_replay(buffer: TensorDictPrioritizedReplayBuffer, path: Path) -> None:
    """Write ``buffer``'s transitions, priorities and cursor under directory ``path``."""
    from rearrange.training.checkpoint import save_tensors

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    n = len(buffer)
    data = buffer.storage[:n].to_dict() if n else {}
    save_tensors({"length": n, "data": data}, path / "storage.pt")
    buffer.sampler.dumps(path / "sampler")
    buffer.writer.dumps(path / "writer")


def load_replay(buffer: TensorDictPrioritizedReplayBuffer, path: Path) -> None:
    """Restore ``save_replay``'s files into the empty ``buffer`` (same capacity, alpha and beta)."""
    from rearrange.training.checkpoint import CheckpointError, load_tensors

    path = Path(path)
    blob = load_tensors(path / "storage.pt")
    if not isinstance(blob, dict) or set(blob) != {"length", "data"}:
        raise CheckpointError(f"{path / 'storage.pt'} is not a replay buffer file")
    n = blob["length"]
    if n > buffer.storage.max_size:
        raise CheckpointError(
            f"{path}: {n} transitions do not fit a replay buffer of capacity {buffer.storage.max_size}"
        )
    if n:
        buffer.extend(TensorDict(blob["data"], batch_size=[n]))
    buffer.sampler.loads(path / "sampler")  # the saved priorities replace extend's default ones
    buffer.writer.loads(path / "writer")
