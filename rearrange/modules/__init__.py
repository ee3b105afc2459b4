"""Learning modules: trunks, rotations, the correlation terms (Eq. 3, Eq. 4), heads, Q network, actor.

Everything here works on TensorDicts or tensors alone; nothing imports the simulator.
"""

from rearrange.modules.actor import (
    GoalMatch,
    PrimitiveMask,
    RearrangeActor,
    action_spec,
    add_exploration,
    mask_action_values,
    put_back_grasps,
    tried_repeats,
)
from rearrange.modules.backbones import (
    FeatureExtractor,
    PixelFeatures,
    Trunk,
    backbone_channels,
    build_backbone,
    imagenet_weights_file,
)
from rearrange.modules.config import BACKBONES, FEATURE_STRIDES, MODES, QNetConfig
from rearrange.modules.correlation import (
    depth_occupancy_correlation,
    goal_similarity,
    grasp_correlation_subtraction,
    outlined_template,
    place_value_map,
    template_similarity,
)
from rearrange.modules.feature_cache import FeatureCache
from rearrange.modules.heads import GraspHead, PlaceHead, PushHead
from rearrange.modules.qnet import DEFAULT_IN_KEYS, ExecutedValueNetwork, RearrangeQNet, RearrangeQNetwork
from rearrange.modules.rotations import RotationFrames, rotate, rotation_angles

_MOVED_TO_TESTING = ("random_observation", "random_transition", "random_legal_action")


def __getattr__(name):
    """The fake-data helpers moved to ``rearrange.testing``; the old names keep working for one release."""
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


__all__ = [
    "BACKBONES",
    "FEATURE_STRIDES",
    "MODES",
    "QNetConfig",
    "FeatureExtractor",
    "PixelFeatures",
    "Trunk",
    "backbone_channels",
    "build_backbone",
    "imagenet_weights_file",
    "RotationFrames",
    "rotate",
    "rotation_angles",
    "goal_similarity",
    "grasp_correlation_subtraction",
    "outlined_template",
    "template_similarity",
    "depth_occupancy_correlation",
    "place_value_map",
    "FeatureCache",
    "PushHead",
    "GraspHead",
    "PlaceHead",
    "DEFAULT_IN_KEYS",
    "RearrangeQNetwork",
    "RearrangeQNet",
    "ExecutedValueNetwork",
    "GoalMatch",
    "PrimitiveMask",
    "RearrangeActor",
    "action_spec",
    "add_exploration",
    "mask_action_values",
    "put_back_grasps",
    "tried_repeats",
]
