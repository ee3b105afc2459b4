"""Simulation side: the ManiSkill3 task, objects, scenarios, heightmaps, robots, primitives and the
TorchRL env. Submodules import ManiSkill lazily, so ``rearrange.envs.actions`` and
``rearrange.envs.workspace`` stay light."""

from __future__ import annotations

from rearrange.lazy import lazy_getattr

_LAZY = {
    "RearrangeEnv": "torchrl_env",
    "EnvConfig": "config",
    "encode_action": "actions",
    "decode_action": "actions",
    "Primitive": "actions",
    "Workspace": "workspace",
    "pixel_to_world": "workspace",
    "world_to_pixel": "workspace",
    "clutter_coefficient": "scenarios",
    "make_scenario": "scenarios",
    "load_scene": "scene_files",
    "save_scene": "scene_files",
    "SceneError": "scene_files",
}

__getattr__ = lazy_getattr(__name__, _LAZY)
__all__ = list(_LAZY)
