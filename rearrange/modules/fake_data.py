"""Deprecated: moved to ``rearrange.testing`` (random observations and transitions without a
simulator). This alias goes in the next release."""

import warnings

from rearrange.testing import random_legal_action, random_observation, random_scene, random_transition

warnings.warn("rearrange.modules.fake_data moved to rearrange.testing", DeprecationWarning, stacklevel=2)

__all__ = ["random_legal_action", "random_observation", "random_scene", "random_transition"]
