"""Learning modules: trunks, rotations, the correlation terms (Eq. 3, Eq. 4), heads, Q network, actor.

Everything here works on TensorDicts or tensors alone; nothing imports the simulator. The names are
imported lazily, so that ``rearrange.modules.config`` (the CLI's choices) loads no torch.
"""

from __future__ import annotations

from rearrange.lazy import lazy_getattr

_LAZY = {
    "GoalMatch": "actor",
    "PrimitiveMask": "actor",
    "SkipTriedRepeats": "actor",
    "SkipGraspsOn": "actor",
    "RearrangeActor": "actor",
    "action_spec": "actor",
    "add_exploration": "actor",
    "mask_action_values": "actor",
    "put_back_grasps": "actor",
    "tried_repeats": "actor",
    "FeatureExtractor": "backbones",
    "PixelFeatures": "backbones",
    "Trunk": "backbones",
    "backbone_channels": "backbones",
    "build_backbone": "backbones",
    "imagenet_weights_file": "backbones",
    "BACKBONES": "config",
    "FEATURE_STRIDES": "config",
    "MODES": "config",
    "QNetConfig": "config",
    "Eq3Config": "config",
    "Eq4Config": "config",
    "depth_occupancy_correlation": "correlation",
    "goal_similarity": "correlation",
    "grasp_correlation_subtraction": "correlation",
    "outlined_template": "correlation",
    "place_value_map": "correlation",
    "template_similarity": "correlation",
    "FeatureCache": "feature_cache",
    "GraspHead": "heads",
    "PlaceHead": "heads",
    "PushHead": "heads",
    "DEFAULT_IN_KEYS": "qnet_module",
    "ExecutedValueNetwork": "qnet_module",
    "RearrangeQNet": "qnet_module",
    "RearrangeQNetwork": "qnet",
    "RotationFrames": "rotations",
    "rotate": "rotations",
    "rotation_angles": "rotations",
}

_MOVED_TO_TESTING = ("random_observation", "random_transition", "random_legal_action")


def _moved_to_testing(name):
    """The fake-data helpers moved to ``rearrange.testing`` (the old names keep working for one release)."""
    if name in _MOVED_TO_TESTING:
        import warnings

        import rearrange.testing

        warnings.warn(
            f"rearrange.modules.{name} moved to rearrange.testing.{name}; the old name goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(rearrange.testing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__getattr__ = lazy_getattr(__name__, _LAZY, fallback=_moved_to_testing)
__all__ = list(_LAZY)
