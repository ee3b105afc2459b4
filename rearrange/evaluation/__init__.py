"""Running episodes and summarising them (the paper's metrics)."""

from .episodes import EpisodeRecord, run_episode, summarize

__all__ = ["EpisodeRecord", "run_episode", "summarize"]
