"""Greedy and epsilon-greedy actors over the flat (primitive, rotation, row, col) action space.

``RearrangeActor`` is a ``TensorDictSequential`` of TorchRL modules:

1. the Q network (``RearrangeQNet``): observations -> ``action_value`` [*B, 3, R, H, W];
2. the skip rules switched on, each a ``TensorDictModule`` writing a bool [*B, 3, R, H, W] mask of
   the actions it skips under its own key (``skip_tried``, ``skip_put_backs``, ``skip_goal_match``;
   below);
3. ``PrimitiveMask`` (a TensorDict module reading its masks by name): sets every illegal primitive's
   whole [R, H, W] block to -inf using ``primitive_mask`` [*B, 3] (and the env's ``rotation_mask``),
   skips the union of the skip masks, and flattens -> ``masked_action_value`` [*B, 3*R*H*W] and the
   matching flat ``action_mask`` [*B, 3*R*H*W] (what ``EGreedyModule`` wants);
4. TorchRL's ``QValueModule`` in categorical mode -> ``action`` int64 [*B] (the flat index of
   ``rearrange.envs.actions.encode_action``) and ``chosen_action_value`` [*B, 1].

``skip_tried_radius`` (off by default; ``SkipTriedRepeats``, and ``SkipGraspsOn`` of the
``put_back_mask``): also masks every action that repeats one of the env's
``tried_actions`` (an action already taken in this episode from a scene that looks like the current
one): the same primitive and rotation (for GRASP, either of its two symmetric rotations) within that
many pixels. The simulation is deterministic, so such a repeat would lead where it led before; without
the rule, a greedy policy whose Q maps do not change with the scene repeats an action that changed
nothing until the step limit. It also skips every GRASP, in any rotation, on the env's
``put_back_mask`` (the footprints of objects that a PLACE put back where they were grasped, while their
surroundings stay unchanged): grasped anywhere, such an object is put back again.

``goal_match`` (``GoalMatch`` and ``SkipGraspsOn`` of its mask, off by default): also masks every GRASP on a pixel where the scene
already matches the goal, Eq. 3's similarity s of the pooled heightmaps at or above a threshold. Eq. 3
only weakens the GRASP head's features there, so a head can still rank such a GRASP first; the rule
makes it illegal. Like the other skips it reads observations only (two heightmaps), never the
simulator's state.

``add_exploration(actor)`` appends TorchRL's ``EGreedyModule`` with ``action_mask_key="action_mask"``, so a
random action is drawn uniformly among the *legal* flat actions only.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import EGreedyModule, QValueModule

from rearrange.envs.actions import NUM_PRIMITIVES, Primitive, decode_action, num_actions
from rearrange.modules.backbones import PixelFeatures
from rearrange.modules.correlation import goal_similarity


def tried_repeats(tried_actions: torch.Tensor, action_shape: tuple[int, int, int, int], radius: float):
    """The repeats of tried actions: [*B, K] flat indices (-1: none) -> bool [*B, 3, R, H, W].

    True at every (primitive, rotation, row, col) of the same primitive and rotation as an entry, and
    within ``radius`` pixels of its (row, col); a GRASP entry also covers rotation k + R / 2, the same
    parallel-jaw grasp turned by half a turn.
    """
    primitives, rotations, height, width = action_shape
    batch = tried_actions.shape[:-1]
    entries = tried_actions.reshape(-1, tried_actions.shape[-1])
    out = torch.zeros(entries.shape[0], primitives, rotations, height, width, dtype=torch.bool, device=entries.device)
    rows = torch.arange(height, device=entries.device)[:, None]
    cols = torch.arange(width, device=entries.device)[None, :]
    for sample, entry in (entries >= 0).nonzero().tolist():
        primitive, rotation, row, col = (
            int(v) for v in decode_action(int(entries[sample, entry]), rotations, height, width)
        )
        disc = (rows - row) ** 2 + (cols - col) ** 2 <= radius**2
        turns = [rotation, (rotation + rotations // 2) % rotations] if primitive == Primitive.GRASP else [rotation]
        for k in turns:
            out[sample, primitive, k] |= disc
    return out.reshape(*batch, primitives, rotations, height, width)


def put_back_grasps(put_back_mask: torch.Tensor, action_shape: tuple[int, int, int, int]) -> torch.Tensor:
    """The GRASPs on marked pixels: bool [*B, 1, H, W] (the env's ``put_back_mask``, or
    ``GoalMatch``'s ``goal_match_mask``) -> bool [*B, 3, R, H, W], True at every rotation of a GRASP on
    a marked pixel."""
    primitives, rotations, height, width = action_shape
    if put_back_mask.dim() < 3 or tuple(put_back_mask.shape[-3:]) != (1, height, width):
        raise ValueError(f"expected a pixel mask [*B, 1, {height}, {width}], got {tuple(put_back_mask.shape)}")
    batch = put_back_mask.shape[:-3]
    out = torch.zeros(*batch, primitives, rotations, height, width, dtype=torch.bool, device=put_back_mask.device)
    out[..., Primitive.GRASP, :, :, :] = put_back_mask.bool()
    return out


class GoalMatch(nn.Module):
    """Where the scene already looks like the goal: Eq. 3's similarity s (``goal_similarity``) of the
    pooled heightmaps (``PixelFeatures``), s >= ``threshold``, each feature cell spread over its
    ``stride`` x ``stride`` pixels.

    Shapes: colour [*B, 3, H, W], depth [*B, 1, H, W], the goal's the same -> bool [*B, 1, H, W].
    ``stride`` and ``window`` are Eq. 3's cell size and window (``QNetConfig.feature_stride``,
    ``eq3.window``); it has no weights.
    """

    def __init__(self, threshold: float, stride: int = 8, window: int = 3):
        super().__init__()
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not 0.0 < threshold <= 1.0:
            raise ValueError(f"goal match threshold={threshold!r} must be in (0, 1]: Eq. 3's similarity is in [0, 1]")
        self.threshold, self.window = float(threshold), window
        self.pixels = PixelFeatures(stride)

    def forward(self, color, depth, goal_color, goal_depth) -> torch.Tensor:
        batch, (height, width) = color.shape[:-3], color.shape[-2:]
        if height % self.pixels.stride or width % self.pixels.stride:
            raise ValueError(f"heightmaps {height} x {width} are not a multiple of the stride {self.pixels.stride}")
        flat = [t.reshape(-1, *t.shape[-3:]) for t in (color, depth, goal_color, goal_depth)]
        similarity = goal_similarity(self.pixels(*flat[:2]), self.pixels(*flat[2:]), self.window)
        matched = similarity >= self.threshold
        cells = matched.repeat_interleave(self.pixels.stride, -2).repeat_interleave(self.pixels.stride, -1)
        return cells.reshape(*batch, 1, height, width)


def mask_action_values(
    action_value: torch.Tensor,
    primitive_mask: torch.Tensor,
    rotation_mask: torch.Tensor | None = None,
    skipped: torch.Tensor | None = None,
):
    """Q maps [*B, 3, R, H, W] and legal primitives bool [*B, 3] (and optionally the legal
    (primitive, rotation) pairs bool [*B, 3, R], the env's ``rotation_mask``) -> (flat masked Q,
    flat mask) [*B, 3RHW]. Illegal entries get -inf. A sample with nothing legal is an error.
    ``skipped`` bool [*B, 3, R, H, W] (``tried_repeats``, ``put_back_grasps``): legal actions masked too, unless that
    would leave a sample with none.
    """
    if primitive_mask.shape[-1] != NUM_PRIMITIVES or action_value.shape[-4] != NUM_PRIMITIVES:
        raise ValueError(
            f"expected primitive_mask [..., 3] and action_value [..., 3, R, H, W], got "
            f"{tuple(primitive_mask.shape)} and {tuple(action_value.shape)}"
        )
    legal = primitive_mask.to(device=action_value.device, dtype=torch.bool)[..., :, None]
    if rotation_mask is not None:
        if rotation_mask.shape[-2:] != action_value.shape[-4:-2]:
            raise ValueError(
                f"expected rotation_mask [..., 3, R] = [..., {tuple(action_value.shape[-4:-2])}], got "
                f"{tuple(rotation_mask.shape)}"
            )
        legal = legal & rotation_mask.to(device=action_value.device, dtype=torch.bool)
    if not legal.flatten(-2).any(-1).all():
        raise ValueError(
            "primitive_mask (with rotation_mask) allows no action for some sample: at least one must be True"
        )
    mask = legal[..., None, None].expand_as(action_value)
    if skipped is not None:
        kept = mask & ~skipped.to(device=mask.device)
        something_left = kept.flatten(-4).any(-1)[..., None, None, None, None]
        mask = torch.where(something_left, kept, mask)
    masked = action_value.masked_fill(~mask, float("-inf"))
    return masked.flatten(-4), mask.flatten(-4)


class SkipTriedRepeats(nn.Module):
    """A skip rule: (``action_value`` [*B, 3, R, H, W], the env's ``tried_actions`` [*B, K]) -> bool
    [*B, 3, R, H, W], the repeats within ``radius`` pixels of an action already taken from a scene that
    looks like the current one (``tried_repeats``)."""

    def __init__(self, radius: float):
        super().__init__()
        if not radius >= 0:
            raise ValueError(f"skip_tried_radius={radius!r} must be >= 0 pixels")
        self.skip_tried_radius = radius

    def forward(self, action_value: torch.Tensor, tried_actions: torch.Tensor) -> torch.Tensor:
        return tried_repeats(tried_actions, tuple(action_value.shape[-4:]), self.skip_tried_radius)


class SkipGraspsOn(nn.Module):
    """A skip rule: (``action_value`` [*B, 3, R, H, W], a pixel mask bool [*B, 1, H, W]: the env's
    ``put_back_mask`` or ``GoalMatch``'s) -> bool [*B, 3, R, H, W], every GRASP on a marked pixel
    (``put_back_grasps``)."""

    def forward(self, action_value: torch.Tensor, pixel_mask: torch.Tensor) -> torch.Tensor:
        if tuple(pixel_mask.shape[:-3]) != tuple(action_value.shape[:-4]):
            raise ValueError(
                f"pixel mask {tuple(pixel_mask.shape)} does not match action_value "
                f"{tuple(action_value.shape)}: expected [*B, 1, H, W] with the same batch"
            )
        return put_back_grasps(pixel_mask, tuple(action_value.shape[-4:]))


class PrimitiveMask(TensorDictModuleBase):
    """``mask_action_values`` as a TensorDict module that reads its masks by name: the Q maps
    (``action_value_key``), ``primitive_mask_key``, the env's ``rotation_mask_key`` (None: masked by
    primitive only) and each of ``skip_keys`` (bool [*B, 3, R, H, W], written by the skip rules before
    it: ``SkipTriedRepeats``, ``SkipGraspsOn``), whose union is skipped; writes ``out_keys`` (the
    flat masked Q values and the flat action mask)."""

    def __init__(
        self,
        action_value_key: NestedKey = "action_value",
        primitive_mask_key: NestedKey = "primitive_mask",
        rotation_mask_key: NestedKey | None = "rotation_mask",
        skip_keys: tuple = (),
        out_keys: tuple = ("masked_action_value", "action_mask"),
    ):
        super().__init__()
        self.action_value_key, self.primitive_mask_key = action_value_key, primitive_mask_key
        self.rotation_mask_key, self.skip_keys = rotation_mask_key, tuple(skip_keys)
        optional = [rotation_mask_key] if rotation_mask_key is not None else []
        self.in_keys = [action_value_key, primitive_mask_key, *optional, *self.skip_keys]
        self.out_keys = list(out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        rotation_mask = None if self.rotation_mask_key is None else tensordict.get(self.rotation_mask_key)
        union = None
        for key in self.skip_keys:
            skip = tensordict.get(key)
            union = skip if union is None else union | skip
        masked, mask = mask_action_values(
            tensordict.get(self.action_value_key), tensordict.get(self.primitive_mask_key), rotation_mask, union
        )
        tensordict.set(self.out_keys[0], masked)
        tensordict.set(self.out_keys[1], mask)
        return tensordict


def action_spec(num_rotations: int, height: int, width: int, device=None) -> Categorical:
    """The categorical spec of the flat action: n = 3 * R * H * W, int64, shape [] (``RearrangeEnv``'s)."""
    return Categorical(num_actions(num_rotations, height, width), shape=(), dtype=torch.int64, device=device)


class RearrangeActor(TensorDictSequential):
    """Greedy actor: Q network -> primitive mask -> argmax. Works on any batch shape.

    Args:
        qnet: a ``RearrangeQNet`` (or any module writing ``action_value`` [*B, 3, R, H, W]).
        spec: the flat action's ``Categorical`` spec, e.g. ``env.action_spec`` or
            ``action_spec(R, H, W)``: its ``n = 3 * R * H * W`` fixes the (square) map size. The actor
            keeps a copy without the env's live mask (it masks from the observation's keys).
        num_rotations: R; defaults to ``qnet.config.num_rotations``.
        action_value_key, primitive_mask_key, action_key: tensordict key names.
        rotation_mask_key: the env's legal (primitive, rotation) pairs [*B, 3, R] (``"rotation_mask"``):
            give it when acting in ``RearrangeEnv``, whose wrist cannot execute every PLACE rotation
            (the env refuses those); None masks by primitive only (e.g. a task of your own).
        skip_tried_radius: pixels (None: off): skip repeats of the env's ``tried_actions`` and GRASPs
            on its ``put_back_mask`` (module doc), read from ``tried_actions_key`` and
            ``put_back_mask_key`` (None: a task without put-back footprints; tried actions only).
        goal_match: a ``GoalMatch`` (None: off): skip GRASPs where the scene matches the goal, read from
            ``heightmap_keys`` (current colour, depth, goal colour, goal depth); its mask is written to
            ``goal_match_key``.
    """

    def __init__(
        self,
        qnet: TensorDictModule,
        spec: Categorical,
        num_rotations: int | None = None,
        *,
        action_value_key: NestedKey = "action_value",
        primitive_mask_key: NestedKey = "primitive_mask",
        action_key: NestedKey = "action",
        masked_action_value_key: NestedKey = "masked_action_value",
        action_mask_key: NestedKey = "action_mask",
        rotation_mask_key: NestedKey | None = None,
        skip_tried_radius: float | None = None,
        tried_actions_key: NestedKey = "tried_actions",
        put_back_mask_key: NestedKey | None = "put_back_mask",
        goal_match: GoalMatch | None = None,
        heightmap_keys: tuple = ("color_heightmap", "depth_heightmap", "goal_color_heightmap", "goal_depth_heightmap"),
        goal_match_key: NestedKey = "goal_match_mask",
        device=None,
    ):
        if num_rotations is None:
            num_rotations = qnet.config.num_rotations
        if not isinstance(spec, Categorical):
            raise ValueError(
                f"spec={type(spec).__name__} must be the flat action's Categorical spec "
                f"(env.action_spec, or rearrange.modules.action_spec(R, H, W))"
            )
        n = int(spec.space.n)
        side = math.isqrt(n // (NUM_PRIMITIVES * num_rotations))
        if NUM_PRIMITIVES * num_rotations * side * side != n:
            raise ValueError(
                f"spec has n={n} actions, which is not 3 * R * H * H for R={num_rotations} and square maps"
            )
        height = width = side
        spec = action_spec(num_rotations, height, width, device)  # the actor's own, without a live mask
        # the skip rules, each a TensorDict module that writes its mask under its own key
        skips, skip_keys = [], []
        if skip_tried_radius is not None:
            skips.append(
                TensorDictModule(
                    SkipTriedRepeats(skip_tried_radius), [action_value_key, tried_actions_key], ["skip_tried"]
                )
            )
            skip_keys.append("skip_tried")
            if put_back_mask_key is not None:
                skips.append(
                    TensorDictModule(SkipGraspsOn(), [action_value_key, put_back_mask_key], ["skip_put_backs"])
                )
                skip_keys.append("skip_put_backs")
        if goal_match is not None:
            skips.append(
                TensorDictModule(goal_match.to(device), in_keys=list(heightmap_keys), out_keys=[goal_match_key])
            )
            skips.append(TensorDictModule(SkipGraspsOn(), [action_value_key, goal_match_key], ["skip_goal_match"]))
            skip_keys.append("skip_goal_match")
        masker = PrimitiveMask(
            action_value_key,
            primitive_mask_key,
            rotation_mask_key,
            skip_keys,
            out_keys=(masked_action_value_key, action_mask_key),
        )
        greedy = QValueModule(
            action_value_key=masked_action_value_key,
            spec=spec,
            out_keys=[action_key, masked_action_value_key, "chosen_action_value"],
        )
        super().__init__(qnet, *skips, masker, greedy)
        self.spec_ = spec
        self.action_dims = (num_rotations, height, width)
        self.action_mask_key = action_mask_key
        self.action_key = action_key
        # a buffer, so that a collector's weight sync carries it to the workers' copies of the actor;
        # non-persistent, so checkpoints do not hold it (``mark_weights_changed``)
        self.register_buffer("weights_version", torch.zeros((), dtype=torch.long, device=device), persistent=False)
        self._caches_version = 0

    def mark_weights_changed(self) -> None:
        """Call on the learner's actor before sending its weights to copies of it elsewhere (TorchRL's
        weight sync). The sync copies the weights in through ``.data``, which torch's version counters
        do not see, so a copy's cached goal and pre-grasp features (``FeatureCache``) would stay those
        of the old weights; a copy that sees ``weights_version`` move on empties its network's caches."""
        self.weights_version.add_(1)

    def forward(self, tensordict, *args, **kwargs):
        version = int(self.weights_version)
        if version != self._caches_version:
            self._caches_version = version
            qnet = self.module[0]
            if hasattr(qnet, "reset_goal_cache"):  # any Q module may be given; RearrangeQNet caches
                qnet.reset_goal_cache()
        return super().forward(tensordict, *args, **kwargs)

    @property
    def action_spec(self) -> Categorical:
        return self.spec_


def add_exploration(
    actor: RearrangeActor, eps_init: float = 1.0, eps_end: float = 0.1, annealing_num_steps: int = 1000, device=None
) -> TensorDictSequential:
    """``actor`` followed by an ``EGreedyModule`` over legal actions; call ``policy[-1].step()`` to anneal."""
    # a spec of its own: EGreedyModule writes each call's mask into its spec
    explore = EGreedyModule(
        action_spec(*actor.action_dims, device=device),
        eps_init=float(eps_init),
        eps_end=float(eps_end),
        annealing_num_steps=annealing_num_steps,
        action_key=actor.action_key,
        action_mask_key=actor.action_mask_key,
        device=device,
    )
    return TensorDictSequential(actor, explore)
