"""Typed, validated configuration of the Q network (every bad value raises a ValueError that names it).

``QNetConfig`` is the single place where the network's knobs live: the backbone, how the R rotations
are computed (``mode``), the two ablation switches of the paper (``grasp_correlation``,
``place_depth_correlation``) and the sizes of the correlation windows. ``dataclasses.replace``
re-validates, so ``replace(config, backbone="vgg16")`` is the way to derive an ablation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:  # torch is imported where a device is checked, so the CLI's choices load without it
    import torch

BACKBONES = ("densenet121", "resnet50", "vgg16", "resnet18")
"""densenet121 is the paper's; resnet50 and vgg16 are its ablations; resnet18 is the small CPU one."""

MODES = ("faithful", "fast")
"""faithful: VPG's rotate-the-input-R-times; fast: trunks on F exact quarter-turn frames, the rest by
rotating feature maps and crops (see ``rearrange.modules.rotations.RotationFrames``)."""

FAST_FRAMES = (1, 2, 4)

PLACE_FEATURES = ("shared", "frozen", "pixels")
SIMILARITY_FEATURES = ("shared", "pixels", "pixel_shapes")
"""What Eq. 4 matches in: the shared (trained) trunks' features, a frozen copy of them as initialised, or
the normalised heightmaps pooled to feature cells (``rearrange.modules.backbones.PixelFeatures``)."""

PLACE_TEMPLATES = ("window", "lifted", "outlined")
"""What Eq. 4's template holds: the whole crop window around the grasp pixel (the paper's), the
pixels that the grasp lifted (``rearrange.modules.correlation.lifted_mask``), or those ringed by bare
table (``rearrange.modules.correlation.outlined_template``)."""

FEATURE_STRIDES = (8, 16, 32)
PIXEL_STRIDES = (2, 4, 8, 16, 32)  # what PixelFeatures may pool over (it has no backbone stages)
"""Heightmap pixels per trunk feature cell: 32 is the paper's (whole backbone); 16 and 8 cut it earlier."""
COLOUR_LEVELS = (2, 3, 4, 5, 6)  # PixelFeatures' colour kernels per RGB axis: 6 gives 216 prototypes, sigma 0.1
PLACE_VALUES = ("eq4", "learned")  # rearrange.modules.place_values.PLACE_VALUE_PARTS
HEIGHT_LEVELS = (3, 4, 5, 7, 9, 13)  # PixelFeatures' height kernels from 0 to 6 cm: 7 gives 1 cm apart, sigma 5 mm

Switch = Union[bool, str]


def _one_of(name: str, value, allowed) -> None:
    if isinstance(value, bool) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not supported: allowed {list(allowed)}")


def _switch(name: str, value: Switch) -> bool:
    """Accept True/False or the YAML-friendly 'on'/'off' for an ablation switch."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in ("on", "off", "true", "false"):
        return value.lower() in ("on", "true")
    raise ValueError(f"{name}={value!r} is not a switch: allowed True/False or 'on'/'off'")


def _pixels_option(name: str, value, allowed, place_features: str) -> None:
    """An option of Eq. 4's pooled heightmaps: None, or one of ``allowed`` with place_features='pixels'."""
    if value is None:
        return
    if isinstance(value, bool) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not supported: allowed {list(allowed)} or None")
    if place_features != "pixels":
        raise ValueError(f"{name}={value} is for place_features='pixels', not {place_features!r}")


def _odd_positive(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1 or value % 2 == 0:
        raise ValueError(f"{name}={value!r} must be an odd integer >= 1 (1, 3, 5, ...)")


def _positive_int(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}={value!r} must be an integer >= 1")


def _non_negative_number(name: str, value, strictly: bool = False) -> None:
    bad = isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
    if bad or value < 0 or (strictly and value == 0):
        bound = "> 0" if strictly else ">= 0"
        raise ValueError(f"{name}={value!r} must be a finite number {bound}")


@dataclass
class QNetConfig:
    """Everything that defines a ``RearrangeQNet``.

    Attributes:
        backbone: one of ``BACKBONES``. Two trunks of it (colour, depth) are shared by all heads.
        weights: ``None`` (random init), ``"imagenet"`` (torchvision's ImageNet weights, read from the
            torch hub cache ``$TORCH_HOME/hub/checkpoints``; never downloaded) or a path to a ``.pth``
            state dict of the torchvision classification model.
        freeze_trunks: keep the trunks fixed (no gradient, BatchNorm in eval mode).
        place_features: one of ``PLACE_FEATURES``, what Eq. 4 matches the template in.
            ``"shared"`` (the paper's Fig. 2): the features of the trunks that all heads share and
            train. ``"frozen"``: a frozen copy of the trunks as they were initialised (``weights``,
            or the seeded random initialisation), so that training the shared trunks on the GRASP
            and PUSH losses cannot wear down the template match. ``"pixels"``: the normalised colour
            and depth heightmaps averaged over feature cells (``PixelFeatures``, no parameters).
            PUSH and GRASP (with Eq. 3) keep the shared trunks in every case. Without ImageNet
            weights, random trunks match far worse than the pixels (docs/reproduction.md measures it).
        feature_stride: one of ``FEATURE_STRIDES``, heightmap pixels per feature cell. 32 (the
            paper's) runs the whole backbone; 8 stops after its second stage, so cells are 4x finer
            (what the Eq. 3 window and the Eq. 4 template crop measure in) and the trunks cheaper.
            The heightmap side must be a multiple of it.
        num_rotations: R, the number of orientations; rotation k means angle k * 2*pi / R.
        mode: ``"faithful"`` or ``"fast"`` (see ``MODES``).
        fast_frames: F in fast mode, the number of exact quarter-turn frames the trunks run on
            (1, 2 or 4; must divide R). 4 makes fast mode exactly equivariant to 90-degree rotations;
            1 runs each trunk once per observation.
        head_hidden: channels between the two convolutions of the PUSH and GRASP heads (VPG: 64).
        head_kernel_size: kernel of the heads' first convolution. ``None``: 1 in faithful mode (the
            paper's 1x1), 3 in fast mode (a 1x1 head commutes with rotating a feature map, so it could
            not tell the rotations inside a quarter turn apart).
        grasp_correlation: Eq. 3 on/off (the ablation switch).
        grasp_similarity_window: odd window, in feature cells, over which Eq. 3 looks for the best
            goal match of each location (its tolerance to small offsets).
        grasp_similarity_features: what Eq. 3's similarity s compares: ``"shared"``, the trunks' features
            (the paper's), or ``"pixels"``, the pooled normalised heightmaps at the trunks' stride
            (``PixelFeatures``), whose current/goal match tells a placed object apart without
            pretrained features, or ``"pixel_shapes"``, those pooled heightmaps times the height profile
            of the 3 x 3 cells around (``feature_sources.PixelShapes``), so that two objects of one
            colour but of different shapes do not match; s always scales the trunks' features (this
            project's levers). No weights depend on it.
        push_correlation: Eq. 3's subtraction before the PUSH head too (off: the paper's PUSH head
            does not see the goal). On, the PUSH head can tell objects already at their goals, which
            a push would knock away, from the rest (this project's lever; docs/ablations.md).
        place_depth_correlation: the occupancy term of Eq. 4 on/off (the ablation switch).
        centre_correlations: compare centred features (each map minus its per-channel spatial mean) in
            Eq. 3's similarity and Eq. 4's template match, as zero-mean normalised cross-correlation;
            False compares the raw post-ReLU features (see ``rearrange.modules.correlation``).
        place_outside_forbidden: Eq. 4's occupancy term counts the cells beyond the heightmap as
            forbidden (off: as free, so that a PLACE half over the workspace's edge looks free; this
            project's lever, docs/ablations.md).
        place_pixel_stride: with ``place_features="pixels"``, heightmap pixels per cell of the pooled
            heightmaps Eq. 4 matches in (one of ``PIXEL_STRIDES``); None: ``feature_stride``. Finer
            cells place more precisely (this project's lever; docs/ablations.md); ``place_crop_cells``
            counts these cells.
        place_colour_levels: with ``place_features="pixels"``, None (the normalised RGB channels) or one
            of ``COLOUR_LEVELS``: Eq. 4 sees each pixel's colour as its Gaussian-kernel responses to a
            grid of that many prototype levels per RGB axis (``backbones.colour_kernels``), so that two
            objects of close but different colours no longer match as one (this project's lever;
            docs/ablations.md). No weights depend on it.
        place_height_levels: with ``place_features="pixels"``, None (the normalised depth channel) or
            one of ``HEIGHT_LEVELS``: Eq. 4 sees each pixel's height as its Gaussian-kernel responses
            to that many prototype heights from 0 to 6 cm (``backbones.height_kernels``), averaged over
            the cell, so that its cosine compares absolute heights and how a cell's pixels split
            between table and object, which the cosine of one depth channel scales away (this
            project's lever; docs/ablations.md). No weights depend on it.
        place_value: one of ``PLACE_VALUES``, what the PLACE head adds to Eq. 4 under its affine map:
            ``"eq4"`` nothing (the PLACE argmax is Eq. 4's), ``"learned"`` a per-pixel MLP over Eq. 4's
            terms and the heights, trained by the PLACE loss (``place_values.LearnedResidual``; this
            project's lever, docs/ablations.md). Weights depend on it.
        place_crop_cells: odd side, in feature cells, of the template cropped around grasp_pixel.
        place_template: one of ``PLACE_TEMPLATES``. ``"window"`` (the paper's): Eq. 4 matches the
            whole crop, so neighbours that stood inside the window are part of the template and of
            the footprint. ``"lifted"``: both keep only the pixels that the grasp emptied (the
            pre-grasp depth heightmap above the current one: the held object, seen leaving), so that
            Eq. 4 compares the object alone (this project's lever; docs/ablations.md). ``"outlined"``:
            ``"lifted"`` with a one-cell ring of bare table around the object
            (``correlation.outlined_template``), so that a larger object of the same colour does not
            match as well as the object's own goal (this project's lever; docs/ablations.md).
        place_occupancy_weight: the weight w of Eq. 4's occupancy term, Q = similarity - w * occupancy
            (> 0; 1 is the paper's). Larger, a look-alike's template match no longer outweighs
            landing on an object that is there now or on another object's goal (this project's
            lever; docs/ablations.md). Eq. 4 has no weights that depend on it.
        occupancy_height: metres above the table from which a heightmap cell counts as occupied.
        occupancy_stride: heightmap pixels per cell of the occupancy grid Eq. 4's depth term uses.
        goal_match_temperature: softmax temperature that locates the held object's own goal (the
            template's best match) so that its goal footprint is not counted as occupied.
        goal_match_dilation: occupancy cells by which that located footprint is grown.
        device: where parameters live (``"cpu"``, ``"cuda"``, ``"cuda:1"``, a ``torch.device``).
    """

    backbone: str = "densenet121"
    weights: Union[str, Path, None] = None
    freeze_trunks: bool = False
    place_features: str = "shared"
    feature_stride: int = 32
    num_rotations: int = 16
    mode: str = "faithful"
    fast_frames: int = 4
    head_hidden: int = 64
    head_kernel_size: Union[int, None] = None
    grasp_correlation: Switch = True
    grasp_similarity_window: int = 3
    push_correlation: Switch = False
    grasp_similarity_features: str = "shared"
    place_depth_correlation: Switch = True
    centre_correlations: bool = True
    place_outside_forbidden: bool = False
    place_pixel_stride: Union[int, None] = None
    place_colour_levels: Union[int, None] = None
    place_height_levels: Union[int, None] = None
    place_value: str = "eq4"
    place_crop_cells: int = 3
    place_template: str = "window"
    place_occupancy_weight: float = 1.0
    occupancy_height: float = 0.01
    occupancy_stride: int = 4
    goal_match_temperature: float = 0.02
    goal_match_dilation: int = 1
    device: Union[str, torch.device] = "cpu"

    def __post_init__(self) -> None:
        self._check_choices()
        self._check_rotations_and_heads()
        self._check_eq4()
        import torch

        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ValueError(f"device={self.device!r} is not a torch device (e.g. 'cpu', 'cuda')") from err

    def _check_choices(self) -> None:
        """The fields that name one of a fixed list, and the trunks' weights."""
        for name, allowed in (
            ("backbone", BACKBONES),
            ("mode", MODES),
            ("grasp_similarity_features", SIMILARITY_FEATURES),
            ("place_features", PLACE_FEATURES),
            ("feature_stride", FEATURE_STRIDES),
            ("fast_frames", FAST_FRAMES),
            ("place_template", PLACE_TEMPLATES),
            ("place_value", PLACE_VALUES),
        ):
            _one_of(name, getattr(self, name), allowed)
        if self.weights is not None and not isinstance(self.weights, (str, Path)):
            raise ValueError(f"weights={self.weights!r} must be None, 'imagenet' or a path to a .pth file")
        if not isinstance(self.freeze_trunks, bool):
            raise ValueError(f"freeze_trunks={self.freeze_trunks!r} must be True or False")

    def _check_rotations_and_heads(self) -> None:
        """R, the fast frames that divide it, the heads' sizes and the ablation switches."""
        _positive_int("num_rotations", self.num_rotations)
        if self.mode == "fast" and self.num_rotations % self.fast_frames:
            raise ValueError(
                f"num_rotations={self.num_rotations} must be a multiple of fast_frames={self.fast_frames} "
                f"in fast mode (allowed fast_frames dividing it: "
                f"{[f for f in FAST_FRAMES if self.num_rotations % f == 0]})"
            )
        _positive_int("head_hidden", self.head_hidden)
        if self.head_kernel_size is not None:
            _odd_positive("head_kernel_size", self.head_kernel_size)
            if self.mode == "fast" and self.head_kernel_size == 1 and self.num_rotations > self.fast_frames:
                raise ValueError(
                    "head_kernel_size=1 in fast mode would give identical Q maps for all rotations inside "
                    "a frame (a 1x1 head commutes with rotating the feature map): allowed 3, 5, ... "
                    "or None"
                )
        self.grasp_correlation = _switch("grasp_correlation", self.grasp_correlation)
        self.push_correlation = _switch("push_correlation", self.push_correlation)
        self.place_depth_correlation = _switch("place_depth_correlation", self.place_depth_correlation)
        _odd_positive("grasp_similarity_window", self.grasp_similarity_window)
        if not isinstance(self.centre_correlations, bool):
            raise ValueError(f"centre_correlations={self.centre_correlations!r} must be True or False")

    def _check_eq4(self) -> None:
        """Eq. 4's cells, template crop, occupancy term and own-goal softmax."""
        for name, allowed in (
            ("place_pixel_stride", PIXEL_STRIDES),
            ("place_colour_levels", COLOUR_LEVELS),
            ("place_height_levels", HEIGHT_LEVELS),
        ):
            _pixels_option(name, getattr(self, name), allowed, self.place_features)
        _odd_positive("place_crop_cells", self.place_crop_cells)
        _non_negative_number("place_occupancy_weight", self.place_occupancy_weight, strictly=True)
        if self.place_occupancy_weight != 1.0 and not self.place_depth_correlation:
            raise ValueError(
                f"place_occupancy_weight={self.place_occupancy_weight!r} weighs Eq. 4's occupancy term, which "
                "place_depth_correlation='off' leaves out: keep the weight 1.0 or turn the term on"
            )
        _non_negative_number("occupancy_height", self.occupancy_height)
        _positive_int("occupancy_stride", self.occupancy_stride)
        _non_negative_number("goal_match_temperature", self.goal_match_temperature, strictly=True)
        if (
            isinstance(self.goal_match_dilation, bool)
            or not isinstance(self.goal_match_dilation, int)
            or self.goal_match_dilation < 0
        ):
            raise ValueError(f"goal_match_dilation={self.goal_match_dilation!r} must be an integer >= 0")

    @property
    def kernel_size(self) -> int:
        """The heads' first-convolution kernel after resolving ``None`` by mode."""
        if self.head_kernel_size is not None:
            return self.head_kernel_size
        return 1 if self.mode == "faithful" else 3

    @classmethod
    def from_dict(cls, values: dict) -> "QNetConfig":
        """Build from a plain mapping (e.g. a YAML section); unknown names raise a ValueError."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown QNetConfig field(s) {unknown}: allowed {sorted(known)}")
        return cls(**values)
