"""Per-primitive masked Huber TD loss at the executed (primitive, rotation, pixel) only (paper Eq. 2).

``RearrangementLoss`` is a TorchRL ``LossModule``. For every sample it reads the executed flat
``action`` (``rearrange.envs.actions`` layout), runs the value network to get ``action_value``
[*B, 3, R, H, W] (or, by default with a ``RearrangeQNet``, only the element(s) it needs: see
"Executed-only evaluation" below), takes the one predicted value Q at that action and compares it
with a label y:

* by default y = the immediate reward ``("next", "reward")`` (gamma = 0, as the paper);
* after ``make_value_estimator(ValueEstimators.TD0, gamma=...)``, y = r + gamma * (1 - terminated) *
  max over the *legal* actions of the target network's Q at the next state (DQN style; the next
  state's ``primitive_mask`` decides what is legal). The target network is a copy of the parameters
  (``delay_value=True``) kept up to date with TorchRL's ``SoftUpdate`` or ``HardUpdate``; without it
  the online parameters, detached, are used.

Reduction: ``loss_push``, ``loss_grasp``, ``loss_place`` are each the mean of ``huber(Q - y)`` over
the samples of the batch that executed that primitive (times TorchRL's ``priority_weight`` when a
prioritized buffer supplies it); a primitive absent from the batch contributes exactly 0 (no NaN).
``loss`` is their sum, so each primitive counts equally whatever its share of the batch. Every
output other than the executed element(s) gets exactly zero gradient.

``symmetric_grasp=True`` also trains, for GRASP samples, rotation k + R/2 at the same pixel with the
same label (a parallel-jaw grasp is symmetric); the GRASP term of a sample is then the mean of the two
Huber values. ``td_error`` = |Q - y| at the executed action is written back into the input
tensordict (shape [*B]) for ``TensorDictPrioritizedReplayBuffer.update_tensordict_priority``.

Executed-only evaluation (``executed_only=True``, the default): the loss needs Q at the executed
element(s) only, so when the value network offers ``executed_values(tensordict, action)`` and
``action_value_shape(tensordict)`` (the protocol ``rearrange.modules.qnet_module.ExecutedValueNetwork``;
``RearrangeQNet`` has both) it asks for just those values: per sample one rotation (two with the
GRASP mirror) of one primitive's head, and only the trunk runs that needs, instead of all 3 heads at
all R rotations. The values and gradients are those of the full maps at
the same elements (with BatchNorm in train mode, each BatchNorm batch is the executed subset of the
full path's: see ``RearrangeQNetwork.executed_values``). Any other ``TensorDictModule`` (or
``executed_only=False``) goes through the full ``action_value`` maps, so the loss stays usable with
other Q networks. The TD(0) label's max over the next state's legal actions always uses the target
network's full maps (without gradient).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators
from torchrl.objectives.value import TD0Estimator

from rearrange.envs.actions import Primitive, decode_action, encode_action
from rearrange.modules.config import QNetConfig
from rearrange.modules.qnet_module import ExecutedValueNetwork

_PRIMITIVE_LOSS_KEYS = {Primitive.PUSH: "loss_push", Primitive.GRASP: "loss_grasp", Primitive.PLACE: "loss_place"}


def huber_loss(predicted: torch.Tensor, label: torch.Tensor, delta: float = 1.0) -> torch.Tensor:
    """Eq. 2, element-wise: 1/2 (Q - y)^2 if |Q - y| < delta, else delta * (|Q - y| - delta / 2).

    With delta = 1 (the paper) this is exactly Eq. 2: torch's ``huber_loss`` without reduction.
    Shapes: any, broadcast -> same.
    """
    predicted, label = torch.broadcast_tensors(predicted, label)
    return F.huber_loss(predicted, label, reduction="none", delta=delta)


class RearrangementLoss(LossModule):
    """Masked per-primitive Huber TD loss for the PUSH / GRASP / PLACE Q maps (module doc).

    Args:
        value_network: a built ``RearrangeQNet`` (or any ``TensorDictModule`` writing
            ``action_value`` [*B, 3, R, H, W]). The loss does not configure it, as TorchRL's
            ``DQNLoss`` does not: the ablation switches (``grasp_correlation``,
            ``place_depth_correlation``) and the backbone are the network's own (``QNetConfig``, or
            ``qnet.set_switches(grasp_correlation=False)`` on a built one).

    Keyword Args:
        symmetric_grasp: also train GRASP at rotation k + R/2 (R must be even).
        delta: the Huber threshold (Eq. 2 has 1).
        delay_value: keep a separate copy of the parameters as the target network of the TD(0) label,
            updated by ``SoftUpdate``/``HardUpdate``. Default False: the immediate-reward label needs
            none (with TD(0) and no copy, the online parameters, detached, give the target).
        executed_only: evaluate the online network at the executed element(s) only when it provides
            ``executed_values`` (module doc); False always computes the full ``action_value`` maps.

    Output keys (``out_keys``): ``loss`` (= sum of the next three), ``loss_push``, ``loss_grasp``,
    ``loss_place``, and ``count_push``, ``count_grasp``, ``count_place`` (samples of each primitive,
    not losses).
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys, changeable with ``set_keys``.

        Attributes:
            action_value: the network's Q maps [*B, 3, R, H, W]. Default ``"action_value"``.
            action: the executed flat action, int64 [*B]. Default ``"action"``.
            primitive_mask: legal primitives [*B, 3], read at ``"next"`` for the TD(0) target.
            reward, done, terminated: read under ``"next"``, as TorchRL rollouts store them.
            priority: where ``td_error`` is written. Default ``"td_error"``.
            priority_weight: importance weights of a prioritized buffer. Default ``"priority_weight"``.
            value_target, value, advantage: names the TD(0) estimator uses internally.
        """

        action_value: NestedKey = "action_value"
        action: NestedKey = "action"
        primitive_mask: NestedKey = "primitive_mask"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        priority: NestedKey = "td_error"
        priority_weight: NestedKey = "priority_weight"
        value_target: NestedKey = "value_target"
        value: NestedKey = "state_value"
        advantage: NestedKey = "advantage"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = None  # labels are the immediate reward until make_value_estimator is called
    out_keys = ["loss", "loss_push", "loss_grasp", "loss_place", "count_push", "count_grasp", "count_place"]

    value_network: TensorDictModule
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(
        self,
        value_network: TensorDictModule,
        *,
        symmetric_grasp: bool = False,
        delta: float = 1.0,
        delay_value: bool = False,
        executed_only: bool = True,
    ):
        super().__init__()
        if isinstance(value_network, QNetConfig):
            raise ValueError(
                "value_network is a QNetConfig: build the network first, RearrangeQNet(config), and pass "
                "it (the loss does not build or configure networks)"
            )
        if not isinstance(value_network, TensorDictModule):
            raise ValueError(
                f"value_network={type(value_network).__name__} must be a TensorDictModule writing "
                f"action_value (e.g. RearrangeQNet)"
            )
        if isinstance(delta, bool) or not isinstance(delta, (int, float)) or delta <= 0:
            raise ValueError(f"delta={delta!r} must be a number > 0")
        if not isinstance(executed_only, bool):
            raise ValueError(f"executed_only={executed_only!r} must be True or False")
        self.executed_only = executed_only
        self.symmetric_grasp = bool(symmetric_grasp)
        self.delta = float(delta)
        self.delay_value = delay_value
        self.reduction = "mean"
        self.convert_to_functional(value_network, "value_network", create_target_params=delay_value)
        self._in_keys = None

    # ---- keys --------------------------------------------------------------------------------------
    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(
                value_target=self.tensor_keys.value_target,
                value=self.tensor_keys.value,
                reward=self.tensor_keys.reward,
                done=self.tensor_keys.done,
                terminated=self.tensor_keys.terminated,
                advantage=self.tensor_keys.advantage,
            )
        self._in_keys = None

    @property
    def in_keys(self):
        if self._in_keys is None:
            keys = self.tensor_keys
            net_keys = list(self.value_network.in_keys)
            self._in_keys = list(
                dict.fromkeys(
                    [
                        keys.action,
                        ("next", keys.reward),
                        ("next", keys.done),
                        ("next", keys.terminated),
                        ("next", keys.primitive_mask),
                        *net_keys,
                        *[("next", k) for k in net_keys],
                    ]
                )
            )
        return self._in_keys

    # ---- labels ------------------------------------------------------------------------------------
    @property
    def value_estimator(self):
        """The TD(0) estimator after ``make_value_estimator``; None means labels are the immediate reward."""
        return self._value_estimator

    @value_estimator.setter
    def value_estimator(self, value) -> None:
        self._value_estimator = value

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams):
        """``ValueEstimators.TD0`` (the only one supported) with ``gamma``: DQN-style discounted labels."""
        if value_type is None:
            value_type = ValueEstimators.TD0
        if value_type != ValueEstimators.TD0:
            raise ValueError(f"value_type={value_type!r} is not supported: allowed [ValueEstimators.TD0]")
        gamma = hyperparams.pop("gamma", None)
        if gamma is None or isinstance(gamma, bool) or not 0.0 <= float(gamma) <= 1.0:
            raise ValueError(f"gamma={gamma!r} must be given, a number in [0, 1]")
        hyperparams.setdefault("device", self._default_device)
        # value_network=None: the loss computes the next-state value itself (max over legal actions)
        self._value_estimator = TD0Estimator(gamma=float(gamma), value_network=None, **hyperparams)
        self.value_type = TD0Estimator
        self._forward_value_estimator_keys()
        return self

    def _labels(self, tensordict: TensorDictBase) -> torch.Tensor:
        keys = self.tensor_keys
        reward = tensordict.get(("next", keys.reward))
        if self._value_estimator is None:
            return reward.reshape(tensordict.shape).detach()
        next_td = tensordict.get("next").select(*self.value_network.in_keys, keys.primitive_mask, strict=False)
        with torch.no_grad(), self.target_value_network_params.to_module(self.value_network):
            next_q = self.value_network(next_td.clone(False)).get(keys.action_value)
        next_legal = next_td.get(keys.primitive_mask).to(device=next_q.device, dtype=torch.bool)
        legal = next_legal[..., :, None, None, None].expand_as(next_q)
        next_value = next_q.masked_fill(~legal, float("-inf")).flatten(-4).amax(-1)
        # a next state with no legal primitive can only be terminal; its value is not used
        next_value = torch.where(torch.isfinite(next_value), next_value, torch.zeros_like(next_value))
        next_value = next_value.reshape(reward.shape).to(reward.device)
        target = self._value_estimator.value_estimate(tensordict, next_value=next_value)
        return target.reshape(tensordict.shape).detach()

    # ---- loss --------------------------------------------------------------------------------------
    @property
    def uses_executed_path(self) -> bool:
        """Whether ``forward`` evaluates the network at the executed element(s) only (module doc)."""
        return self.executed_only and isinstance(self.value_network, ExecutedValueNetwork)

    def _predicted(self, tensordict: TensorDictBase, td: TensorDictBase):
        """Q at the executed action [*B], Q at its GRASP mirror [*B] (None without it), the primitive [*B]."""
        keys = self.tensor_keys
        network = self.value_network
        executed = self.uses_executed_path
        with self.value_network_params.to_module(network):
            if executed:
                num_rotations, height, width = network.action_value_shape(td)[-3:]
            else:
                network(td)
                q = td.get(keys.action_value)  # [*B, 3, R, H, W]
                num_rotations, height, width = q.shape[-3:]
            action = tensordict.get(keys.action).reshape(tensordict.shape)
            if not executed:
                action = action.to(q.device)
            primitive, rotation, row, col = decode_action(action, num_rotations, height, width)
            wanted = [action]
            if self.symmetric_grasp:
                if num_rotations % 2:
                    raise ValueError(f"symmetric_grasp needs an even number of rotations, got R={num_rotations}")
                mirrored = encode_action(
                    primitive, (rotation + num_rotations // 2) % num_rotations, row, col, num_rotations, height, width
                )
                # only GRASP uses its mirror: the others ask for their own action again (computed once)
                wanted.append(torch.where(primitive == Primitive.GRASP, mirrored, action))
            wanted = torch.stack(wanted, dim=-1)  # [*B, 1 or 2]
            if executed:
                values = network.executed_values(td, wanted)
            else:
                values = q.flatten(-4).gather(-1, wanted)
        primitive = primitive.to(values.device)
        return values[..., 0], (values[..., 1] if self.symmetric_grasp else None), primitive

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        td = tensordict.clone(False)
        predicted, mirrored_q, primitive = self._predicted(tensordict, td)  # [*B]
        label = self._labels(td).to(predicted)  # same device and dtype

        per_sample = huber_loss(predicted, label, self.delta)
        if mirrored_q is not None:
            both = 0.5 * (per_sample + huber_loss(mirrored_q, label, self.delta))
            per_sample = torch.where(primitive == Primitive.GRASP, both, per_sample)
        weight = self._maybe_get_priority_weight(tensordict)
        if weight is not None:
            per_sample = per_sample * weight.to(per_sample).reshape(per_sample.shape)

        out = {}
        for p, name in _PRIMITIVE_LOSS_KEYS.items():
            chosen = primitive == p
            count = chosen.sum()
            # where(), not a product: a masked-out sample can never turn the sum into NaN
            out[name] = torch.where(chosen, per_sample, torch.zeros_like(per_sample)).sum() / count.clamp_min(1)
            out["count" + name[4:]] = count.detach().to(per_sample.dtype)
        out["loss"] = out["loss_push"] + out["loss_grasp"] + out["loss_place"]

        td_error = (predicted - label).abs().detach()
        tensordict.set(keys.priority, td_error.to(tensordict.device) if tensordict.device else td_error, inplace=True)
        return TensorDict(out, batch_size=[])
