"""Policies that act through the same flat action index as the learned ones. Imported lazily, so
that ``rearrange.policies.spec`` (what the CLI and a parallel evaluation's main process need) loads
no torch or simulator."""

from __future__ import annotations

import importlib

_LAZY = {"TrainedPolicy": "checkpoint", "OraclePolicy": "oracle", "RandomLegalPolicy": "oracle"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_LAZY)
