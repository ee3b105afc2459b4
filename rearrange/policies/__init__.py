"""Policies that act through the same flat action index as the learned ones."""

from .checkpoint import TrainedPolicy
from .oracle import OraclePolicy, RandomLegalPolicy

__all__ = ["OraclePolicy", "RandomLegalPolicy", "TrainedPolicy"]
