"""Policies that act through the same flat action index as the learned ones. Imported lazily, so
that ``rearrange.policies.spec`` (what the CLI and a parallel evaluation's main process need) loads
no torch or simulator."""

from __future__ import annotations

from rearrange.lazy import lazy_getattr

_LAZY = {
    "load_policy": "checkpoint",
    "TrainedPolicy": "checkpoint",
    "SHIPPED_POLICY": "shipped",
    "OraclePolicy": "oracle",
    "RandomLegalPolicy": "oracle",
}

__getattr__ = lazy_getattr(__name__, _LAZY)
__all__ = list(_LAZY)
