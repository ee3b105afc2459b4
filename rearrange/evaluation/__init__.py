"""Running episodes and summarising them (the paper's metrics). Imported lazily, so that
``rearrange.evaluation.parallel`` can start its worker server before this process imports the
simulator."""

from __future__ import annotations

from rearrange.lazy import lazy_getattr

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

__getattr__ = lazy_getattr(__name__, _LAZY)
__all__ = list(_LAZY)
