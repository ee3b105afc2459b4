"""Test data: random observations and transitions with the environment's TensorDict keys, for tests,
benchmarks and trying the modules without a simulator (``rearrange.modules`` exported them before).

The scenes are smooth blobs (round objects) of random colour and height on an empty table, so that
interpolation in rotations behaves as it would on real heightmaps. ``primitive_mask`` follows the
environment's rule (PLACE only while holding, PUSH and GRASP only while not) and the pre-grasp maps
are zeros when nothing is held, as docs/conventions.md specifies.
"""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDict

from rearrange.envs.actions import encode_action


def random_scene(num: int, size: int, num_objects: int = 3, generator: torch.Generator | None = None):
    """(colour [num, 3, S, S] in [0, 1], depth [num, 1, S, S] metres) with ``num_objects`` blobs each."""
    coords = torch.arange(size, dtype=torch.float32)
    rows, cols = torch.meshgrid(coords, coords, indexing="ij")
    color = torch.full((num, 3, size, size), 0.1)
    depth = torch.zeros(num, 1, size, size)
    radius = size / 14
    for n in range(num):
        for _ in range(num_objects):
            centre = torch.randint(size // 5, size - size // 5, (2,), generator=generator).float()
            blob = torch.exp(-((rows - centre[0]) ** 2 + (cols - centre[1]) ** 2) / (2 * radius**2))
            height = 0.02 + 0.04 * torch.rand((), generator=generator)
            depth[n, 0] = torch.maximum(depth[n, 0], height * blob)
            color[n] = torch.maximum(color[n], blob * torch.rand(3, 1, 1, generator=generator))
    return color.clamp(0.0, 1.0), depth


def random_observation(
    batch_size: Sequence[int] | int = (),
    size: int = 64,
    holding: bool | None = None,
    generator: torch.Generator | None = None,
) -> TensorDict:
    """A TensorDict with every observation key of docs/conventions.md, of batch shape ``batch_size``.

    ``holding=None`` draws it per sample; True/False fixes it.
    """
    batch = (batch_size,) if isinstance(batch_size, int) else tuple(batch_size)
    num = 1
    for dim in batch:
        num *= dim
    color, depth = random_scene(num, size, generator=generator)
    goal_color, goal_depth = random_scene(num, size, generator=generator)
    grasp_color, grasp_depth = random_scene(num, size, generator=generator)
    if holding is None:
        held = torch.rand(num, generator=generator) < 0.5
    else:
        held = torch.full((num,), bool(holding))
    grasp_color = grasp_color * held.view(-1, 1, 1, 1)
    grasp_depth = grasp_depth * held.view(-1, 1, 1, 1)
    grasp_pixel = torch.stack(
        [
            torch.zeros(num, dtype=torch.int64),
            torch.randint(size // 4, 3 * size // 4, (num,), generator=generator),
            torch.randint(size // 4, 3 * size // 4, (num,), generator=generator),
        ],
        dim=1,
    )
    grasp_pixel = grasp_pixel * held.view(-1, 1)
    data = {
        "color_heightmap": color,
        "depth_heightmap": depth,
        "goal_color_heightmap": goal_color,
        "goal_depth_heightmap": goal_depth,
        "grasp_color_heightmap": grasp_color,
        "grasp_depth_heightmap": grasp_depth,
        "grasp_pixel": grasp_pixel,
        "holding": held.view(-1, 1),
        "primitive_mask": torch.stack([~held, ~held, held], dim=1),
    }
    return TensorDict({k: v.reshape(*batch, *v.shape[1:]) for k, v in data.items()}, batch_size=batch)


def random_legal_action(
    primitive_mask: torch.Tensor, num_rotations: int, size: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """A uniformly random legal primitive per sample, at a random rotation and pixel: int64 [*B]."""
    shape = primitive_mask.shape[:-1]
    flat_mask = primitive_mask.reshape(-1, 3).to(torch.float32)
    primitive = torch.multinomial(flat_mask, 1, generator=generator).squeeze(-1)
    num = primitive.numel()
    rotation = torch.randint(0, num_rotations, (num,), generator=generator)
    row = torch.randint(0, size, (num,), generator=generator)
    col = torch.randint(0, size, (num,), generator=generator)
    return encode_action(primitive, rotation, row, col, num_rotations, size, size).reshape(shape)


def random_transition(
    batch_size: Sequence[int] | int = 4,
    size: int = 64,
    num_rotations: int = 4,
    generator: torch.Generator | None = None,
) -> TensorDict:
    """Observation, a random legal ``action`` and a ``"next"`` sub-tensordict (observation, reward, done)."""
    data = random_observation(batch_size, size, generator=generator)
    data["action"] = random_legal_action(data["primitive_mask"], num_rotations, size, generator)
    following = random_observation(batch_size, size, generator=generator)
    shape = data.batch_size
    following["reward"] = torch.rand(*shape, 1, generator=generator)
    following["done"] = torch.zeros(*shape, 1, dtype=torch.bool)
    following["terminated"] = torch.zeros(*shape, 1, dtype=torch.bool)
    data["next"] = following
    return data
