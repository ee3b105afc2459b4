"""Greedy and epsilon-greedy actors over the flat (primitive, rotation, row, col) action space.

``RearrangeActor`` is a ``TensorDictSequential`` of three TorchRL modules:

1. the Q network (``RearrangeQNet``): observations -> ``action_value`` [*B, 3, R, H, W];
2. ``PrimitiveMask`` (a ``TensorDictModule``): sets every illegal primitive's whole [R, H, W] block to
   -inf using ``primitive_mask`` [*B, 3] and flattens -> ``masked_action_value`` [*B, 3*R*H*W], and the
   matching flat ``action_mask`` [*B, 3*R*H*W] (what ``EGreedyModule`` wants);
3. TorchRL's ``QValueModule`` in categorical mode -> ``action`` int64 [*B] (the flat index of
   ``rearrange.envs.actions.encode_action``) and ``chosen_action_value`` [*B, 1].

``add_exploration(actor)`` appends TorchRL's ``EGreedyModule`` with ``action_mask_key="action_mask"``, so a
random action is drawn uniformly among the *legal* flat actions only.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import EGreedyModule, QValueModule

from rearrange.envs.actions import NUM_PRIMITIVES, num_actions


def mask_action_values(action_value: torch.Tensor, primitive_mask: torch.Tensor):
    """Q maps [*B, 3, R, H, W] and legal primitives bool [*B, 3] -> (flat masked Q, flat mask) [*B, 3RHW].

    Illegal primitives get -inf over their whole block. A sample with no legal primitive is an error.
    """
    if primitive_mask.shape[-1] != NUM_PRIMITIVES or action_value.shape[-4] != NUM_PRIMITIVES:
        raise ValueError(f"expected primitive_mask [..., 3] and action_value [..., 3, R, H, W], got "
                         f"{tuple(primitive_mask.shape)} and {tuple(action_value.shape)}")
    primitive_mask = primitive_mask.to(device=action_value.device, dtype=torch.bool)
    if not primitive_mask.any(-1).all():
        raise ValueError("primitive_mask allows no primitive for some sample: at least one must be True")
    mask = primitive_mask[..., :, None, None, None].expand_as(action_value)
    masked = action_value.masked_fill(~mask, float("-inf"))
    return masked.flatten(-4), mask.flatten(-4)


class PrimitiveMask(nn.Module):
    """``mask_action_values`` as a module (wrap it in a ``TensorDictModule``)."""

    def forward(self, action_value: torch.Tensor, primitive_mask: torch.Tensor):
        return mask_action_values(action_value, primitive_mask)


def action_spec(num_rotations: int, height: int, width: int, device=None) -> Categorical:
    """The categorical spec of the flat action: n = 3 * R * H * W, int64, shape []."""
    return Categorical(num_actions(num_rotations, height, width), shape=(), dtype=torch.int64, device=device)


class RearrangeActor(TensorDictSequential):
    """Greedy actor: Q network -> primitive mask -> argmax. Works on any batch shape.

    Args:
        qnet: a ``RearrangeQNet`` (or any module writing ``action_value`` [*B, 3, R, H, W]).
        heightmap_size: (H, W), which fixes the size of the action spec.
        num_rotations: R; defaults to ``qnet.config.num_rotations``.
        action_value_key, primitive_mask_key, action_key: tensordict key names.
    """

    def __init__(self, qnet: TensorDictModule, heightmap_size: tuple[int, int] = (224, 224),
                 num_rotations: int | None = None, *, action_value_key: NestedKey = "action_value",
                 primitive_mask_key: NestedKey = "primitive_mask", action_key: NestedKey = "action",
                 masked_action_value_key: NestedKey = "masked_action_value",
                 action_mask_key: NestedKey = "action_mask", device=None):
        if num_rotations is None:
            num_rotations = qnet.config.num_rotations
        height, width = heightmap_size
        spec = action_spec(num_rotations, height, width, device)
        masker = TensorDictModule(PrimitiveMask(), in_keys=[action_value_key, primitive_mask_key],
                                  out_keys=[masked_action_value_key, action_mask_key])
        greedy = QValueModule(action_value_key=masked_action_value_key, spec=spec,
                              out_keys=[action_key, masked_action_value_key, "chosen_action_value"])
        super().__init__(qnet, masker, greedy)
        self.spec_ = spec
        self.action_dims = (num_rotations, height, width)
        self.action_mask_key = action_mask_key
        self.action_key = action_key

    @property
    def action_spec(self) -> Categorical:
        return self.spec_


def add_exploration(actor: RearrangeActor, eps_init: float = 1.0, eps_end: float = 0.1,
                    annealing_num_steps: int = 1000, device=None) -> TensorDictSequential:
    """``actor`` followed by an ``EGreedyModule`` over legal actions; call ``policy[-1].step()`` to anneal."""
    # a spec of its own: EGreedyModule writes each call's mask into its spec
    explore = EGreedyModule(action_spec(*actor.action_dims, device=device), eps_init=float(eps_init),
                            eps_end=float(eps_end), annealing_num_steps=annealing_num_steps,
                            action_key=actor.action_key, action_mask_key=actor.action_mask_key, device=device)
    return TensorDictSequential(actor, explore)

