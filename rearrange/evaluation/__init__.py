"""Running episodes and summarising them (the paper's metrics)."""

from .episodes import EpisodeRecord, record_from_episode, run_episode, run_episodes, summarize
from .failures import FAILURE_CAUSES, episode_facts, failure_cause

__all__ = [
    "EpisodeRecord",
    "FAILURE_CAUSES",
    "episode_facts",
    "failure_cause",
    "record_from_episode",
    "run_episode",
    "run_episodes",
    "summarize",
]
