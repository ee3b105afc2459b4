"""The replay buffer: TorchRL's prioritized buffer over compactly stored transitions.

VPG-style experience replay: priorities are the TD errors the loss writes (``td_error``). Colour
heightmaps are stored as uint8 and height maps as float16 (about 4x less memory than float32);
``decompress`` restores float32 for the network.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer

COLOR_KEYS = ("color_heightmap", "goal_color_heightmap", "grasp_color_heightmap")
DEPTH_KEYS = ("depth_heightmap", "goal_depth_heightmap", "grasp_depth_heightmap")
OTHER_KEYS = ("grasp_pixel", "holding", "primitive_mask")
NEXT_KEYS = ("reward", "done", "terminated", "grasp_success", "push_success")


def _compress_obs(td: TensorDictBase) -> dict:
    out = {k: (td[k].clamp(0, 1) * 255).round().to(torch.uint8) for k in COLOR_KEYS}
    out.update({k: td[k].to(torch.float16) for k in DEPTH_KEYS})
    out.update({k: td[k] for k in OTHER_KEYS})
    return out


def compress(transition: TensorDictBase, with_next_observation: bool) -> TensorDict:
    """One transition (observation, ``action``, ``next`` outcome) -> its stored form."""
    nxt = transition["next"]
    next_part = {k: nxt[k] for k in NEXT_KEYS}
    if with_next_observation:  # only a discounted (TD(0)) target needs s'
        next_part.update(_compress_obs(nxt))
    data = {**_compress_obs(transition), "action": transition["action"], "next": next_part}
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
    return TensorDictPrioritizedReplayBuffer(alpha=alpha, beta=beta, storage=LazyTensorStorage(capacity),
                                             priority_key="td_error")
