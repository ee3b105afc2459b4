"""Feature-based multi-action tabletop rearrangement on TorchRL + ManiSkill3.

The public API is in the subpackages (``docs/api.md``, one section each): ``envs`` (the ManiSkill3
task and the TorchRL env), ``modules`` (trunks, heads, Q network, actor), ``objectives`` (the loss),
``training``, ``evaluation``, ``policies`` and ``testing`` (fake observations for tests). ``import
rearrange`` imports none of them, because torch, TorchRL and ManiSkill are slow to import: each is
imported on first use (``rearrange.envs`` or ``from rearrange import envs``).
"""

import importlib

__all__ = ["envs", "modules", "objectives", "training", "evaluation", "policies", "testing"]


def __getattr__(name):
    if name in __all__:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
