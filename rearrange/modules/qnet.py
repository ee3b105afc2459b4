"""The Q network: the environment's observation keys -> ``action_value`` [3, R, H, W] (before masking).

``RearrangeQNetwork`` is the tensor-level ``nn.Module``; ``RearrangeQNet`` wraps it as a TorchRL
``TensorDictModule`` reading the DESIGN.md keys (renameable with ``set_keys``). Layout of the output:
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

Rotation equivariance: if all heightmaps (current, goal, pre-grasp) and grasp_pixel's (row, col) are
rotated about the workspace centre by theta_m, then for PUSH and GRASP ``Q'[k]`` at the rotated pixel
equals ``Q[(k - m) mod R]`` at the original pixel, and for PLACE ``Q'[k]`` is ``Q[k]`` rotated (its k
is a yaw change). It holds exactly (up to float rounding) for quarter turns, in both modes (fast
mode needs F = 4 for that; F = 2 gives half turns, F = 1 none). For the other multiples of 360/R it
holds approximately: in faithful mode within interpolation error (the tests see about 10% of the Q
range with random-init trunks on 64 x 64 maps at 45 degrees), in fast mode only as far as the
backbone's features are themselves rotation-equivariant.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

from rearrange.modules.backbones import FeatureExtractor
from rearrange.modules.config import QNetConfig
from rearrange.modules.feature_cache import FeatureCache
from rearrange.modules.heads import GraspHead, PlaceHead, PushHead
from rearrange.modules.rotations import TRUNK_STRIDE, RotationFrames, evaluate_rotated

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


class RearrangeQNetwork(nn.Module):
    """Heightmaps -> Q maps [*B, 3, R, H, W]; see the module doc for modes and rotation semantics.

    Args:
        config: a ``QNetConfig`` (default: the paper's DenseNet121 network, faithful mode).
        **overrides: fields of ``QNetConfig`` to replace, e.g. ``backbone="resnet18", mode="fast"``.
    """

    def __init__(self, config: QNetConfig | None = None, **overrides):
        super().__init__()
        config = replace(config or QNetConfig(), **overrides)
        self.config = config
        self.device_ = torch.device(config.device)
        self.features = FeatureExtractor(config.backbone, config.weights, config.freeze_trunks, self.device_)
        channels = self.features.out_channels
        self.push_head = PushHead(channels, config.head_hidden, config.kernel_size, self.device_)
        self.grasp_head = GraspHead(channels, config.head_hidden, config.kernel_size, config.grasp_correlation,
                                    config.grasp_similarity_window, self.device_)
        self.place_head = PlaceHead(config.num_rotations, config.place_crop_cells, config.place_depth_correlation,
                                    config.occupancy_height, config.occupancy_stride, config.goal_match_temperature,
                                    config.goal_match_dilation, self.device_)
        self.goal_cache = FeatureCache()
        self.grasp_cache = FeatureCache()

    # ablation switches, changeable on a built network (the loss passes them through)
    @property
    def grasp_correlation(self) -> bool:
        return self.grasp_head.grasp_correlation

    @grasp_correlation.setter
    def grasp_correlation(self, on: bool) -> None:
        self.config = replace(self.config, grasp_correlation=on)
        self.grasp_head.grasp_correlation = self.config.grasp_correlation

    @property
    def place_depth_correlation(self) -> bool:
        return self.place_head.place_depth_correlation

    @place_depth_correlation.setter
    def place_depth_correlation(self, on: bool) -> None:
        self.config = replace(self.config, place_depth_correlation=on)
        self.place_head.place_depth_correlation = self.config.place_depth_correlation

    @property
    def num_rotations(self) -> int:
        return self.config.num_rotations

    def reset_goal_cache(self) -> None:
        """Forget cached goal and pre-grasp features (they are also invalidated by content; see FeatureCache)."""
        self.goal_cache.clear()
        self.grasp_cache.clear()

    def frames(self, height: int, width: int) -> RotationFrames:
        config = self.config
        if height != width or height % TRUNK_STRIDE:
            raise ValueError(f"heightmaps must be square with a side that is a multiple of {TRUNK_STRIDE}, "
                             f"got {height} x {width}")
        if config.mode == "faithful":
            return RotationFrames.faithful(config.num_rotations, height, width)
        return RotationFrames.fast(config.num_rotations, config.fast_frames, height, width)

    def forward(self, color, depth, goal_color, goal_depth, grasp_color, grasp_depth, grasp_pixel) -> torch.Tensor:
        batch_shape = color.shape[:-3]
        height, width = color.shape[-2:]
        color, depth, goal_color, goal_depth, grasp_color, grasp_depth = (
            self._flat_maps(name, x, channels) for name, x, channels in (
                ("color", color, 3), ("depth", depth, 1), ("goal_color", goal_color, 3),
                ("goal_depth", goal_depth, 1), ("grasp_color", grasp_color, 3), ("grasp_depth", grasp_depth, 1)))
        grasp_pixel = grasp_pixel.to(self.device_).reshape(-1, 3)
        frames = self.frames(height, width)
        n, num_frames, steps = color.shape[0], frames.num_frames, frames.steps_per_frame

        current = self._frame_features(color, depth, frames, None)  # [N, F, C, h, w]
        goal = self._frame_features(goal_color, goal_depth, frames, self.goal_cache)
        pre_grasp = self._frame_features(grasp_color, grasp_depth, frames, self.grasp_cache)

        canvas = frames.canvas
        flat_current, flat_goal = current.flatten(0, 1), goal.flatten(0, 1)
        push = evaluate_rotated(self.push_head, [flat_current], frames.step_angles, canvas)
        grasp = evaluate_rotated(self.grasp_head, [flat_current, flat_goal], frames.step_angles, canvas)
        # [N*F, steps, Hc, Wc] -> heightmap frame; k = f * steps + s is the row-major (f, s) order
        push = frames.from_frames(push.view(n, num_frames, steps, *canvas)).reshape(n, -1, height, width)
        grasp = frames.from_frames(grasp.view(n, num_frames, steps, *canvas)).reshape(n, -1, height, width)
        place = self.place_head(pre_grasp, goal, grasp_pixel, depth, goal_depth, grasp_depth, frames)
        q = torch.stack([push, grasp, place], dim=1)  # [N, 3, R, H, W]
        return q.reshape(*batch_shape, *q.shape[1:])

    def _flat_maps(self, name: str, x: torch.Tensor, channels: int) -> torch.Tensor:
        if not torch.is_tensor(x) or not x.is_floating_point() or x.dim() < 3 or x.shape[-3] != channels:
            shape = tuple(x.shape) if torch.is_tensor(x) else type(x).__name__
            raise ValueError(f"{name} must be a float tensor [..., {channels}, H, W], got {shape}")
        return x.to(self.device_).reshape(-1, *x.shape[-3:])

    def _frame_features(self, color, depth, frames: RotationFrames, cache: FeatureCache | None) -> torch.Tensor:
        def compute(maps: torch.Tensor) -> torch.Tensor:  # [n, 4, H, W] -> [n, F, C, h, w]
            views = frames.to_frames(maps).flatten(0, 1)
            features = self.features(views[:, :3], views[:, 3:])
            return features.view(maps.shape[0], frames.num_frames, *features.shape[1:])

        maps = torch.cat([color, depth], dim=1)
        if cache is not None and self._may_cache():
            return cache(maps, compute, self.features.state_key())
        return compute(maps)

    def _may_cache(self) -> bool:
        """Cached features are exact only for a deterministic trunk that needs no gradient."""
        if self.config.mode != "fast":
            return False
        trunks_train = self.features.color_trunk.training or self.features.depth_trunk.training
        needs_grad = torch.is_grad_enabled() and any(p.requires_grad for p in self.features.parameters())
        return not trunks_train and not needs_grad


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

    def __init__(self, config: QNetConfig | None = None, *, in_keys: Mapping[str, NestedKey] | None = None,
                 out_key: NestedKey = DEFAULT_OUT_KEY, **overrides):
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

    @property
    def config(self) -> QNetConfig:
        return self.module.config

    @property
    def grasp_correlation(self) -> bool:
        return self.module.grasp_correlation

    @grasp_correlation.setter
    def grasp_correlation(self, on: bool) -> None:
        self.module.grasp_correlation = on

    @property
    def place_depth_correlation(self) -> bool:
        return self.module.place_depth_correlation

    @place_depth_correlation.setter
    def place_depth_correlation(self, on: bool) -> None:
        self.module.place_depth_correlation = on

    def reset_goal_cache(self) -> None:
        self.module.reset_goal_cache()


def _checked_keys(base: Mapping[str, NestedKey], updates: Mapping[str, NestedKey]) -> dict[str, NestedKey]:
    unknown = sorted(set(updates) - set(base))
    if unknown:
        raise ValueError(f"unknown input role(s) {unknown}: allowed {sorted(base)} and 'action_value'")
    merged = dict(base)
    merged.update(updates)
    return merged
