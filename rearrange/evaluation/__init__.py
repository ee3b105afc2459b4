"""Running episodes and summarising them (the paper's metrics). Imported lazily, so that
``rearrange.evaluation.parallel`` can start its worker server before this process imports the
simulator."""

from __future__ import annotations

import importlib

_LAZY = {
    "EpisodeRecord": "episodes",
    "record_from_episode": "episodes",
    "run_episode": "episodes",
    "run_episodes": "episodes",
    "summarize": "episodes",
    "FAILURE_CAUSES": "failures",
    "episode_facts": "failures",
    "failure_cause": "failures",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_LAZY)
