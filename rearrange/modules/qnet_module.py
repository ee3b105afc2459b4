"""``RearrangeQNet``: the Q network as a TorchRL ``TensorDictModule``, observation keys -> ``action_value``.

It reads one key per input role (``DEFAULT_IN_KEYS``, the keys of docs/conventions.md), renameable
with ``set_keys``, and writes ``action_value`` float32 [*B, 3, R, H, W] (``RearrangeQNetwork``'s
layout). ``ExecutedValueNetwork`` is what ``RearrangementLoss``'s executed-only path needs of a value
network; ``RearrangeQNet`` has it.
"""

from __future__ import annotations

from typing import Mapping, Protocol, runtime_checkable

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey

from rearrange.modules.config import QNetConfig
from rearrange.modules.qnet import RearrangeQNetwork

DEFAULT_IN_KEYS: dict[str, NestedKey] = {
    "color": "color_heightmap",
    "depth": "depth_heightmap",
    "goal_color": "goal_color_heightmap",
    "goal_depth": "goal_depth_heightmap",
    "grasp_color": "grasp_color_heightmap",
    "grasp_depth": "grasp_depth_heightmap",
    "grasp_pixel": "grasp_pixel",
}
DEFAULT_OUT_KEY: NestedKey = "action_value"


@runtime_checkable
class ExecutedValueNetwork(Protocol):
    """What ``RearrangementLoss``'s executed-only path needs of a value network (``RearrangeQNet``
    has both): Q at given flat actions without the full maps, and the shape of those maps."""

    def action_value_shape(self, tensordict) -> torch.Size:
        """(3, R, H, W): one sample's ``action_value`` shape, without computing it."""
        ...

    def executed_values(self, tensordict, action: torch.Tensor) -> torch.Tensor:
        """Q at the flat ``action`` [*B] or [*B, K] only: [*B] or [*B, K], equal to the full maps there."""
        ...


class RearrangeQNet(TensorDictModule):
    """TorchRL module: observation keys -> ``action_value`` float32 [*B, 3, R, H, W].

    Args:
        config: a ``QNetConfig``; ``**overrides`` replace its fields (``backbone="resnet18"``, ...).
        in_keys: optional mapping from input role (``DEFAULT_IN_KEYS``'s names: color, depth, goal_color,
            goal_depth, grasp_color, grasp_depth, grasp_pixel) to the tensordict key to read.
        out_key: where to write the Q maps (default ``"action_value"``).

    Example:
        >>> qnet = RearrangeQNet(backbone="resnet18", mode="fast", num_rotations=8)
        >>> td = qnet(td)  # td["action_value"].shape == (*td.batch_size, 3, 8, H, W)
    """

    def __init__(
        self,
        config: QNetConfig | None = None,
        *,
        in_keys: Mapping[str, NestedKey] | None = None,
        out_key: NestedKey = DEFAULT_OUT_KEY,
        **overrides,
    ):
        keys = _checked_keys(DEFAULT_IN_KEYS, in_keys or {})
        super().__init__(RearrangeQNetwork(config, **overrides), in_keys=keys, out_keys=[out_key])

    def set_keys(self, **keys: NestedKey) -> "RearrangeQNet":
        """Rename inputs by role (``color="rgb_map"``) or the output (``action_value="q"``)."""
        out_key = keys.pop("action_value", None)
        current = dict(zip(self._kwargs, self.in_keys))
        current = _checked_keys(current, keys)
        self.in_keys = [current[role] for role in self._kwargs]
        if out_key is not None:
            self.out_keys = [out_key]
        return self

    @property
    def network(self) -> RearrangeQNetwork:
        return self.module

    def action_value_shape(self, tensordict) -> torch.Size:
        """(3, R, H, W): the shape of one sample's ``action_value``, without computing it."""
        height, width = tensordict.get(self.in_keys[0]).shape[-2:]
        return torch.Size((3, self.config.num_rotations, height, width))

    def executed_values(self, tensordict, action: torch.Tensor) -> torch.Tensor:
        """Q at the flat ``action`` [*B] or [*B, K] only, from the tensordict's inputs: [*B] or [*B, K].

        Equal to ``self(tensordict)["action_value"]`` at those elements (values and gradients; see
        ``RearrangeQNetwork.executed_values`` for what is saved and for BatchNorm in train mode).
        Writes nothing into ``tensordict``. ``RearrangementLoss`` trains with this when it is present.
        """
        inputs = {role: tensordict.get(key) for role, key in zip(self._kwargs, self.in_keys)}
        return self.module.executed_values(**inputs, action=action)

    @property
    def config(self) -> QNetConfig:
        return self.module.config

    @property
    def grasp_correlation(self) -> bool:
        return self.module.grasp_correlation

    @property
    def place_depth_correlation(self) -> bool:
        return self.module.place_depth_correlation

    def set_switches(self, **switches) -> "RearrangeQNet":
        """``RearrangeQNetwork.set_switches`` of the wrapped network; returns ``self``."""
        self.module.set_switches(**switches)
        return self

    def switched(self, **switches):
        """``RearrangeQNetwork.switched`` of the wrapped network (a context manager)."""
        return self.module.switched(**switches)

    def reset_goal_cache(self) -> None:
        self.module.reset_goal_cache()


def _checked_keys(base: Mapping[str, NestedKey], updates: Mapping[str, NestedKey]) -> dict[str, NestedKey]:
    unknown = sorted(set(updates) - set(base))
    if unknown:
        raise ValueError(f"unknown input role(s) {unknown}: allowed {sorted(base)} and 'action_value'")
    merged = dict(base)
    merged.update(updates)
    return merged
