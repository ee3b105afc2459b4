"""Learning modules: trunks, rotations, the correlation terms (Eq. 3, Eq. 4), heads, Q network, actor.

Everything here works on TensorDicts or tensors alone; nothing imports the simulator.
"""

from rearrange.modules.actor import (
    PrimitiveMask,
    RearrangeActor,
    action_spec,
    add_exploration,
    mask_action_values,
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
    place_value_map,
    template_similarity,
)
from rearrange.modules.fake_data import random_legal_action, random_observation, random_transition
from rearrange.modules.feature_cache import FeatureCache
from rearrange.modules.heads import GraspHead, PlaceHead, PushHead
from rearrange.modules.qnet import DEFAULT_IN_KEYS, RearrangeQNet, RearrangeQNetwork
from rearrange.modules.rotations import RotationFrames, rotate, rotation_angles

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
    "template_similarity",
    "depth_occupancy_correlation",
    "place_value_map",
    "FeatureCache",
    "random_observation",
    "random_transition",
    "random_legal_action",
    "PushHead",
    "GraspHead",
    "PlaceHead",
    "DEFAULT_IN_KEYS",
    "RearrangeQNetwork",
    "RearrangeQNet",
    "PrimitiveMask",
    "RearrangeActor",
    "action_spec",
    "add_exploration",
    "mask_action_values",
    "tried_repeats",
]
