"""The Q network: heightmaps -> Q maps [3, R, H, W] (before masking), in full or at executed actions only.

``RearrangeQNetwork`` is the tensor-level ``nn.Module``; ``rearrange.modules.qnet_module.RearrangeQNet``
wraps it as a TorchRL ``TensorDictModule`` reading the keys of docs/conventions.md. Layout of the output:
``action_value[..., p, k, i, j]`` is the Q value of primitive p (PUSH, GRASP, PLACE) at rotation k and
pixel (row i, col j), the same layout as ``rearrange.envs.actions.encode_action`` flattens.

Meaning of rotation k (both modes): angle theta_k = 2*pi*k/R; PUSH pushes along (cos, sin) theta_k in
(col, row) coordinates, GRASP closes the gripper along that axis, PLACE turns the held object by
theta_k relative to how it lay in the pre-grasp view.

Modes (``QNetConfig.mode``; geometry in ``rearrange.modules.rotations``):

* ``faithful`` (VPG): each input is zero-padded to a canvas and rotated by -theta_k for every k, the
  trunks run R times per observation, the PUSH/GRASP maps are rotated back by +theta_k. PLACE pairs
  pre-grasp frame a with goal frame a + k. Nothing is cached.
* ``fast``: the trunks run on F in {1, 2, 4} exact quarter turns of the unpadded input (F = 4 by
  default); inside a quarter turn the PUSH/GRASP *feature maps* and the PLACE *template crops* are
  rotated instead. Goal and pre-grasp features are cached across calls (``FeatureCache``, in eval
  mode and without gradient to the trunks); ``reset_goal_cache()`` empties the caches.

What Eq. 4 matches in and what Eq. 3's similarity compares are parts of
``rearrange.modules.feature_sources`` (``Eq4Config.features``, ``Eq3Config.similarity``):
by default the shared pair of trunks that every head reads (the paper's Fig. 2); a source of its own
(a frozen copy of the trunks, the pooled heightmaps) computes the goal and pre-grasp features for
Eq. 4 (cached in fast mode even while the network trains, since they are deterministic), or the
maps Eq. 3's similarity compares. What a PUSH or GRASP head makes of the goal is a part of
``rearrange.modules.goal_inputs``.

Rotation equivariance: if all heightmaps (current, goal, pre-grasp) and grasp_pixel's (row, col) are
rotated about the workspace centre by theta_m, then for PUSH and GRASP ``Q'[k]`` at the rotated pixel
equals ``Q[(k - m) mod R]`` at the original pixel, and for PLACE ``Q'[k]`` is ``Q[k]`` rotated (its k
is a yaw change). It holds exactly (up to float rounding) for quarter turns, in both modes (fast
mode needs F = 4 for that; F = 2 gives half turns, F = 1 none). For the other multiples of 360/R it
holds approximately: in faithful mode within interpolation error (the tests see about 10% of the Q
range with random-init trunks on 64 x 64 maps at 45 degrees), in fast mode only as far as the
backbone's features are themselves rotation-equivariant.

Executed-only evaluation (``RearrangeQNetwork.executed_values``, what the loss trains with): Q at given
flat actions only, equal to ``forward(...)`` at those elements (values and gradients) but computing, per
sample, only what its primitive and rotation need. See that method for the work saved and for how
BatchNorm in train mode is handled.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace

import torch
from torch import nn

from rearrange.envs.actions import Primitive
from rearrange.modules.backbones import FeatureExtractor, PixelFeatures
from rearrange.modules.config import QNetConfig
from rearrange.modules.executed_plan import ExecutedMaps, needed_views, plan_executed_maps
from rearrange.modules.feature_cache import FeatureCache
from rearrange.modules.feature_sources import EQ3_SIMILARITY_SOURCES, EQ4_FEATURE_SOURCES
from rearrange.modules.goal_inputs import PUSH_GOAL_INPUTS
from rearrange.modules.heads import GraspHead, PlaceHead, PushHead
from rearrange.modules.own_goals import CLAIM_RULES, OWN_GOAL_PARTS, RIVAL_RULES, UncontestedSimilarity
from rearrange.modules.place_templates import PLACE_TEMPLATE_PARTS
from rearrange.modules.place_values import PLACE_VALUE_PARTS
from rearrange.modules.rotations import RotationFrames, evaluate_rotated, pad_center, quarter_turns, rotate


class RearrangeQNetwork(nn.Module):
    """Heightmaps -> Q maps [*B, 3, R, H, W]; see the module doc for modes and rotation semantics.

    Args:
        config: a ``QNetConfig`` (default: the paper's DenseNet121 network, faithful mode).
        **overrides: fields of ``QNetConfig`` to replace, e.g. ``backbone="resnet18", mode="fast"``
            or ``eq4=dict(features="pixels")`` (a section given as a mapping starts from its defaults).
    """

    def __init__(self, config: QNetConfig | None = None, **overrides):
        super().__init__()
        config = replace(config or QNetConfig(), **overrides)
        self.config = config
        self.device_ = torch.device(config.device)
        self.features = FeatureExtractor(
            config.backbone, config.weights, config.freeze_trunks, self.device_, config.feature_stride
        )
        channels = self.features.out_channels
        self.push_head = PushHead(
            channels,
            hidden=config.head_hidden,
            kernel_size=config.kernel_size,
            device=self.device_,
            goal_input=PUSH_GOAL_INPUTS[config.eq3.push](config.eq3.window, config.centre_correlations),
        )
        self.grasp_head = GraspHead(
            channels,
            hidden=config.head_hidden,
            kernel_size=config.kernel_size,
            grasp_correlation=config.eq3.grasp,
            similarity_window=config.eq3.window,
            device=self.device_,
            centred=config.centre_correlations,
        )
        self.place_head = PlaceHead(
            config.num_rotations,
            crop_cells=config.eq4.crop_cells,
            place_depth_correlation=config.eq4.occupancy,
            occupancy_height=config.eq4.occupancy_height,
            occupancy_stride=config.eq4.occupancy_stride,
            goal_match_temperature=config.eq4.own_goal_temperature,
            goal_match_dilation=config.eq4.own_goal_dilation,
            device=self.device_,
            centred=config.centre_correlations,
            outside_forbidden=config.eq4.outside_forbidden,
            template=PLACE_TEMPLATE_PARTS[config.eq4.template](),
            occupancy_weight=config.eq4.occupancy_weight,
            residual=PLACE_VALUE_PARTS[config.eq4.value](self.device_),
            sub_rotations=config.eq4.sub_rotations,
            own_goal=OWN_GOAL_PARTS[config.eq4.own_goal](config.eq4),
        )
        # what Eq. 4 matches in and what Eq. 3's similarity compares (rearrange.modules.feature_sources)
        self.eq4_features = EQ4_FEATURE_SOURCES[config.eq4.features](config, self.features)
        self.eq3_similarity = EQ3_SIMILARITY_SOURCES[config.eq3.similarity](config, self.features)
        if config.eq3.uncontested:  # s kept only where no other object matches the goal better
            self.eq3_similarity = UncontestedSimilarity(
                self.eq3_similarity,
                self.eq4_features.extractor,
                config.eq4.occupancy_height,
                config.num_rotations,
                config.eq4.crop_cells,
                config.eq3.uncontested_margin,
                centred=config.centre_correlations,
                claims=CLAIM_RULES[config.eq3.claimants] if config.eq3.free_goal_claims else None,
                first_frame_turned=config.eq3.blocker_frames == "first",
                rivals=RIVAL_RULES[config.eq3.rivals],
            )
        self.goal_cache = FeatureCache()
        self.grasp_cache = FeatureCache()
        self.register_load_state_dict_pre_hook(_renamed_state_keys)

    # ablation switches (QNetConfig's eq3.grasp, eq4.occupancy): read-only here,
    # changed on a built network through set_switches (for good) or switched (for a block)
    @property
    def grasp_correlation(self) -> bool:
        return self.grasp_head.grasp_correlation

    @property
    def place_depth_correlation(self) -> bool:
        return self.place_head.place_depth_correlation

    def set_switches(self, *, grasp_correlation=None, place_depth_correlation=None) -> "RearrangeQNetwork":
        """Turn the ablation switches of a built network on or off (None: keep): Eq. 3's subtraction in
        the GRASP head, Eq. 4's occupancy term in the PLACE head. Validated like ``QNetConfig``
        (a bad value raises ValueError and changes nothing); the config follows: the occupancy term's
        weight (``eq4.occupancy_weight``, kept by the PLACE head) reads 1.0 while the term is off and
        the head's again once it is on. Returns ``self``."""
        eq3, eq4 = self.config.eq3, self.config.eq4
        if grasp_correlation is not None:
            eq3 = replace(eq3, grasp=grasp_correlation)
        if place_depth_correlation is not None:
            on = replace(eq4, occupancy=place_depth_correlation, occupancy_weight=1.0).occupancy  # validated
            eq4 = replace(eq4, occupancy=on, occupancy_weight=self.place_head.occupancy_weight if on else 1.0)
        self.config = replace(self.config, eq3=eq3, eq4=eq4)
        self.grasp_head.grasp_correlation = self.config.eq3.grasp
        self.place_head.place_depth_correlation = self.config.eq4.occupancy
        return self

    @contextmanager
    def switched(self, **switches):
        """``with qnet.switched(grasp_correlation=False): ...``: ``set_switches`` for the block, then
        the switches as they were."""
        before = dict(grasp_correlation=self.grasp_correlation, place_depth_correlation=self.place_depth_correlation)
        self.set_switches(**switches)
        try:
            yield self
        finally:
            self.set_switches(**before)

    @property
    def num_rotations(self) -> int:
        return self.config.num_rotations

    def reset_goal_cache(self) -> None:
        """Forget cached goal and pre-grasp features (they are also invalidated by content; see
        FeatureCache), and make the trunks' inference copies re-read the weights
        (``Trunk.weights_changed``): a weight sync through ``.data`` ends in this call."""
        self.features.weights_changed()
        self.goal_cache.clear()
        self.grasp_cache.clear()
        self.eq4_features.reset()
        self.eq3_similarity.reset()

    @property
    def place_extractor(self) -> FeatureExtractor | PixelFeatures:
        """What Eq. 4 reads (``Eq4Config.features``): the shared trunks, their frozen copy, or pixels."""
        return self.eq4_features.extractor

    def frames(self, height: int, width: int) -> RotationFrames:
        config = self.config
        stride = config.feature_stride
        if height != width or height % stride:
            raise ValueError(
                f"heightmaps must be square with a side that is a multiple of {stride} (feature_stride), "
                f"got {height} x {width}"
            )
        if config.mode == "faithful":
            return RotationFrames.faithful(config.num_rotations, height, width)
        return RotationFrames.fast(config.num_rotations, config.fast_frames, height, width)

    def forward(self, color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel) -> torch.Tensor:
        batch_shape = color.shape[:-3]
        height, width = color.shape[-2:]
        color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel = self._flat_inputs(
            color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel
        )
        frames = self.frames(height, width)
        n, num_frames, steps = color.shape[0], frames.num_frames, frames.steps_per_frame

        observations = {"current": (color, depth), "goal": (goal_color, goal_depth)}

        def compute(extractor, observation: str, cache):  # an equation's own features of an observation
            return self._frame_features(*observations[observation], frames, cache, extractor)

        current = self._frame_features(color, depth, frames, None)  # [N, F, C, h, w]
        goal = self._frame_features(goal_color, goal_depth, frames, self.goal_cache)
        place_goal = self.eq4_features.goal_features(goal, compute)
        pre_grasp = self._frame_features(grasp_color, grasp_depth, frames, self.grasp_cache, self.place_extractor)

        canvas = frames.canvas
        flat_current = current.flatten(0, 1)
        # what a head with Eq. 3 adds to the current features: the goal's, and the similarity's own maps
        goal_inputs = [goal.flatten(0, 1)] + [m.flatten(0, 1) for m in self.eq3_similarity.compared_maps(compute)]
        push_inputs = [flat_current] + self.push_head.goal_input.goal_inputs(lambda: goal_inputs)
        push = evaluate_rotated(self.push_head, push_inputs, frames.step_angles, canvas)
        grasp = evaluate_rotated(self.grasp_head, [flat_current] + goal_inputs, frames.step_angles, canvas)
        # [N*F, steps, Hc, Wc] -> heightmap frame; k = f * steps + s is the row-major (f, s) order
        push = frames.from_frames(push.view(n, num_frames, steps, *canvas)).reshape(n, -1, height, width)
        grasp = frames.from_frames(grasp.view(n, num_frames, steps, *canvas)).reshape(n, -1, height, width)
        place = self.place_head(pre_grasp, place_goal, grasp_pixel, depth, goal_depth, grasp_depth, frames)
        q = torch.stack([push, grasp, place], dim=1)  # [N, 3, R, H, W]
        return q.reshape(*batch_shape, *q.shape[1:])

    def executed_values(
        self, color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel, action
    ) -> torch.Tensor:
        """Q at the given flat actions only: ``forward(...)`` at those elements, at a fraction of the cost.

        Args:
            color ... grasp_pixel: as ``forward`` (batch shape [*B]).
            action: int64 [*B] (one action per sample) or [*B, K] (K per sample, e.g. the executed
                action and its GRASP mirror k + R/2), flat indices in ``rearrange.envs.actions``'s
                layout over (primitive, rotation, row, col).

        Returns:
            float [*B] or [*B, K]: ``out[..., a] == forward(...)[..., p, k, i, j]`` for
            ``(p, k, i, j) = decode_action(action[..., a])``, up to float rounding (1e-5), and with the
            same gradient with respect to every parameter (see BatchNorm below for train mode).

        What is computed, per sample (F frames, R/F steps per frame, k = f * (R/F) + s; see the
        module doc): a PUSH or GRASP action needs the current observation's trunk features of frame
        f only (faithful mode: the input rotated by -theta_k, one trunk run instead of R), and its
        head at step s only; GRASP with Eq. 3 also needs the goal's features of frame f. PLACE needs
        no current features and no PUSH/GRASP head, but its Eq. 4 pairs every pre-grasp frame with
        every goal frame (and the occupancy term's own-goal softmax runs over all k), so a PLACE
        sample needs the goal and pre-grasp features of all F frames and the whole PLACE head, which
        is cheap. Nothing is computed twice: actions of one sample that share a frame (e.g. GRASP
        k and k + R/2 with F = 1) share its trunk run, and actions that share (primitive, rotation)
        share the head's map. No feature cache is used (this path is for training, with gradient).

        Batching, and BatchNorm: the trunks run once per observation (current, goal, pre-grasp) on
        all samples' needed views together, and each PUSH/GRASP head once per step s, as ``forward``
        does, so in eval mode the values and gradients are ``forward``'s. In train mode BatchNorm
        normalises over the executed views only (VPG's choice), so the values differ from
        ``forward``'s through the batch statistics alone (docs/architecture.md, "Executed-only
        values and BatchNorm", says why). A call with a single view needs a trunk's last map larger
        than 1 x 1: train on 64 x 64 heightmaps or larger.
        """
        batch_shape = color.shape[:-3]
        height, width = color.shape[-2:]
        color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel = self._flat_inputs(
            color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel
        )
        frames = self.frames(height, width)
        n = color.shape[0]
        action = torch.as_tensor(action, device=self.device_)
        extra = action.dim() - len(batch_shape)
        if tuple(action.shape[: len(batch_shape)]) != tuple(batch_shape) or extra not in (0, 1):
            raise ValueError(
                f"action must be int64 [*B] or [*B, K] with B={tuple(batch_shape)}, got {tuple(action.shape)}"
            )
        plan = plan_executed_maps(action.reshape(n, -1), frames.num_rotations, height, width)
        views = needed_views(
            plan,
            frames.steps_per_frame,
            frames.num_frames,
            push_reads_goal=self.push_head.goal_input.reads_goal,
            grasp_reads_goal=self.grasp_head.goal_input.reads_goal,
            place_has_own_trunks=self.eq4_features.own_features,
        )

        features = self._executed_features(
            color, depth, goal_color, goal_depth, grasp_color, grasp_depth, views, frames
        )
        positions, values = self._pixel_head_values(plan, features, frames)
        if plan.place:
            where, picked = self._place_values(plan, features, frames, grasp_pixel, depth, goal_depth, grasp_depth)
            positions += where
            values.append(picked)
        if not values:
            out = color.new_zeros(0)
        else:
            order = torch.tensor(positions, device=self.device_).argsort()
            out = torch.cat(values)[order]
        return out.reshape(*batch_shape, *action.shape[len(batch_shape) :])

    def _executed_features(self, color, depth, goal_color, goal_depth, grasp_color, grasp_depth, views, frames):
        """The trunk features ``executed_values`` needs: one call per observation, as ``forward``'s,
        on the needed (sample, frame) ``views`` only."""
        features = {
            "current": self._view_features(color, depth, views["current"], frames),
            "goal": self._view_features(goal_color, goal_depth, views["goal"], frames),
        }
        place_observations = {"goal": (goal_color, goal_depth)}
        correlated_observations = {"current": (color, depth), "goal": (goal_color, goal_depth)}

        def on_place_views(extractor, observation: str, cache):  # Eq. 4's own features
            return self._view_features(*place_observations[observation], views["place"], frames, extractor)

        def on_correlated_views(extractor, observation: str, cache):  # Eq. 3's similarity's own maps
            return self._view_features(*correlated_observations[observation], views["correlated"], frames, extractor)

        features["place_goal"] = self.eq4_features.goal_features(features["goal"], on_place_views)
        features["pre_grasp"] = self._view_features(
            grasp_color, grasp_depth, views["place"], frames, self.place_extractor
        )
        features["similarity"] = self.eq3_similarity.compared_maps(on_correlated_views)
        return features

    def _pixel_head_values(self, plan: "ExecutedMaps", features: dict, frames: RotationFrames):
        """PUSH and GRASP values of ``plan``: one head call per step s (as ``forward``'s), on the actions
        at that step only -> (their flat positions, [tensor of values, ...])."""
        steps = frames.steps_per_frame
        current, current_row = features["current"]

        def with_goal(views):  # the inputs a head with Eq. 3 adds to the current features
            pairs = [features["goal"]] + features["similarity"]
            return [maps[self._rows(rows, views)] for maps, rows in pairs]

        positions, values = [], []
        # the canvas forward's evaluate_rotated picks for all steps together (it changes the border)
        padded = not all(quarter_turns(a) == 0 for a in frames.step_angles)
        for p, head in ((Primitive.PUSH, self.push_head), (Primitive.GRASP, self.grasp_head)):
            by_step = {}
            for s, k in sorted(plan.pixel[p]):
                by_step.setdefault(k % steps, []).append((s, k))
            for step, keys in sorted(by_step.items()):
                views = [(s, k // steps) for s, k in keys]
                inputs = [current[self._rows(current_row, views)]]
                inputs += head.goal_input.goal_inputs(lambda views=views: with_goal(views))
                maps = evaluate_rotated(head, inputs, [frames.step_angles[step]], frames.canvas, padded=padded)
                for frame in sorted({f for _, f in views}):
                    local = [m for m, (_, f) in enumerate(views) if f == frame]
                    q = frames.from_frame(maps[local], frame)  # [m, 1, H, W] in the heightmap frame
                    picks = [
                        (position, m_local, i, j)
                        for m_local, m in enumerate(local)
                        for position, i, j in plan.pixel[p][keys[m]]
                    ]
                    where, index, rows, cols = zip(*picks)
                    positions.extend(where)
                    values.append(q[list(index), 0, list(rows), list(cols)])
        return positions, values

    def _place_values(self, plan: "ExecutedMaps", features: dict, frames, grasp_pixel, depth, goal_depth, grasp_depth):
        """PLACE values of ``plan``: the whole head (all F x F frame pairs, all k) for the PLACE samples
        only -> (their flat positions, values)."""
        samples = sorted(plan.place)
        sample_views = [(s, a) for s in samples for a in range(frames.num_frames)]
        place_goal, place_goal_row = features["place_goal"]
        pre_grasp, grasp_row = features["pre_grasp"]
        goal_frames = place_goal[self._rows(place_goal_row, sample_views)]
        grasp_frames = pre_grasp[self._rows(grasp_row, sample_views)]
        shape = (len(samples), frames.num_frames, *goal_frames.shape[1:])
        chosen = torch.tensor(samples, device=self.device_)
        q = self.place_head(
            grasp_frames.view(shape),
            goal_frames.view(shape),
            grasp_pixel[chosen],
            depth[chosen],
            goal_depth[chosen],
            grasp_depth[chosen],
            frames,
        )  # [m, R, H, W]
        picks = [(position, m, k, i, j) for m, s in enumerate(samples) for position, k, i, j in plan.place[s]]
        where, index, ks, rows, cols = zip(*picks)
        return list(where), q[list(index), list(ks), list(rows), list(cols)]

    def _view_features(
        self, color, depth, views, frames: RotationFrames, extractor: FeatureExtractor | PixelFeatures | None = None
    ):
        """Trunk features of the (sample, frame) ``views`` in one call: -> ([M, C, h, w], {view: row})."""
        if not views:
            return None, {}
        by_frame = {}
        for s, f in sorted(views):
            by_frame.setdefault(f, []).append(s)
        maps = torch.cat([color, depth], dim=1)
        parts, rows = [], {}
        for f, samples in by_frame.items():
            index = torch.tensor(samples, device=maps.device)
            # as RotationFrames.to_frames, for these samples and this frame only
            parts.append(rotate(pad_center(maps[index], *frames.canvas), -frames.frame_angles[f]))
            first = len(rows)
            rows.update({(s, f): first + m for m, s in enumerate(samples)})
        images = torch.cat(parts)
        return (extractor or self.features)(images[:, :3], images[:, 3:]), rows

    def _rows(self, rows: dict, views) -> torch.Tensor:
        return torch.tensor([rows[v] for v in views], device=self.device_, dtype=torch.long)

    def _flat_inputs(self, color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel):
        """The seven inputs with the batch flattened to N and moved to the network's device."""
        maps = tuple(
            self._flat_maps(name, x, channels)
            for name, x, channels in (
                ("color", color, 3),
                ("depth", depth, 1),
                ("goal_color", goal_color, 3),
                ("goal_depth", goal_depth, 1),
                ("grasp_color", grasp_color, 3),
                ("grasp_depth", grasp_depth, 1),
            )
        )
        return maps + (grasp_pixel.to(self.device_).reshape(-1, 3),)

    def _flat_maps(self, name: str, x: torch.Tensor, channels: int) -> torch.Tensor:
        if not torch.is_tensor(x) or not x.is_floating_point() or x.dim() < 3 or x.shape[-3] != channels:
            shape = tuple(x.shape) if torch.is_tensor(x) else type(x).__name__
            raise ValueError(f"{name} must be a float tensor [..., {channels}, H, W], got {shape}")
        return x.to(self.device_).reshape(-1, *x.shape[-3:])

    def _frame_features(
        self,
        color,
        depth,
        frames: RotationFrames,
        cache: FeatureCache | None,
        extractor: FeatureExtractor | PixelFeatures | None = None,
    ) -> torch.Tensor:
        extractor = extractor or self.features

        def compute(maps: torch.Tensor) -> torch.Tensor:  # [n, 4, H, W] -> [n, F, C, h, w]
            views = frames.to_frames(maps).flatten(0, 1)
            features = extractor(views[:, :3], views[:, 3:])
            return features.view(maps.shape[0], frames.num_frames, *features.shape[1:])

        maps = torch.cat([color, depth], dim=1)
        if cache is not None and self._may_cache(extractor):
            return cache(maps, compute, extractor.state_key())
        return compute(maps)

    def _may_cache(self, extractor: FeatureExtractor | PixelFeatures) -> bool:
        """Cached features are exact only for a deterministic trunk that needs no gradient."""
        if self.config.mode != "fast":
            return False
        needs_grad = torch.is_grad_enabled() and any(p.requires_grad for p in extractor.parameters())
        return extractor.is_deterministic() and not needs_grad


_RENAMED_STATE_KEYS = {"place_trunks.": "eq4_features.extractor."}
"""Old state-dict prefixes (saved runs, policy files) -> today's module names."""


def _renamed_state_keys(module, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, error_msgs):
    """Load a state dict saved before Eq. 4's features became a part (``place_trunks`` -> ``eq4_features``)."""
    for old, new in _RENAMED_STATE_KEYS.items():
        for key in [k for k in state_dict if k.startswith(prefix + old)]:
            state_dict[prefix + new + key[len(prefix + old) :]] = state_dict.pop(key)
