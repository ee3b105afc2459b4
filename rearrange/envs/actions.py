"""The flat action index over (primitive, rotation, row, col).

One integer names one action: ``index = ((primitive * R + rotation) * H + row) * W + col`` with the
primitive order PUSH = 0, GRASP = 1, PLACE = 2 (docs/conventions.md). ``encode_action`` and ``decode_action``
are the only places that know this layout; both accept Python ints, NumPy integer arrays and
integer torch tensors (element-wise).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
import torch


class Primitive(IntEnum):
    PUSH = 0
    GRASP = 1
    PLACE = 2


NUM_PRIMITIVES = len(Primitive)


class Action(NamedTuple):
    primitive: int
    rotation: int
    row: int
    col: int


def num_actions(num_rotations: int, height: int, width: int) -> int:
    """Size of the flat action space: 3 * R * H * W."""
    return NUM_PRIMITIVES * num_rotations * height * width


def _is_integer(x) -> bool:
    if isinstance(x, torch.Tensor):
        return not (x.is_floating_point() or x.is_complex() or x.dtype == torch.bool)
    if isinstance(x, np.ndarray):
        return np.issubdtype(x.dtype, np.integer)
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _check_range(name: str, value, upper: int) -> None:
    lo = value.min() if hasattr(value, "min") and getattr(value, "ndim", 0) else value
    hi = value.max() if hasattr(value, "max") and getattr(value, "ndim", 0) else value
    if int(lo) < 0 or int(hi) >= upper:
        raise ValueError(f"{name}={value!r} is out of range: allowed 0 <= {name} < {upper}")


def encode_action(primitive, rotation, row, col, num_rotations: int = 16, height: int = 224, width: int = 224):
    """(primitive, rotation, row, col) -> flat index. Raises ValueError on an out-of-range part."""
    for name, value, upper in (
        ("primitive", primitive, NUM_PRIMITIVES),
        ("rotation", rotation, num_rotations),
        ("row", row, height),
        ("col", col, width),
    ):
        if not _is_integer(value):
            raise ValueError(f"{name}={value!r} must be an integer")
        _check_range(name, value, upper)
    return ((primitive * num_rotations + rotation) * height + row) * width + col


def decode_action(index, num_rotations: int = 16, height: int = 224, width: int = 224) -> Action:
    """Flat index -> Action(primitive, rotation, row, col). Raises ValueError on a bad index."""
    if not _is_integer(index):
        raise ValueError(
            f"action={index!r} must be an integer flat index (int64), not {type(index).__name__}"
            + (f" of dtype {index.dtype}" if hasattr(index, "dtype") else "")
        )
    _check_range("action", index, num_actions(num_rotations, height, width))
    col = index % width
    rest = index // width
    row = rest % height
    rest = rest // height
    rotation = rest % num_rotations
    primitive = rest // num_rotations
    if isinstance(index, (int, np.integer)):
        return Action(int(primitive), int(rotation), int(row), int(col))
    return Action(primitive, rotation, row, col)
