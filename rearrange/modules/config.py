"""Typed, validated configuration of the Q network (every bad value raises a ValueError that names it).

``QNetConfig`` is the single place where the network's knobs live: the backbone and how the R
rotations are computed (``mode``), and two sections, ``eq3`` (``Eq3Config``) and ``eq4``
(``Eq4Config``), with the paper's two ablation switches (``eq3.grasp``, ``eq4.occupancy``) and
everything else each equation reads. ``dataclasses.replace`` re-validates, so
``replace(config, backbone="vgg16")`` or ``replace(config, eq4=replace(config.eq4, template="lifted"))``
derives an ablation. The fields' old flat names (``place_template``, ...; ``RENAMED_FIELDS``) still
load from mappings (``QNetConfig.from_dict``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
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
"""What Eq. 4 matches in (``Eq4Config.features``): the shared (trained) trunks' features, a frozen copy of
them as initialised, or the normalised heightmaps pooled to cells (``backbones.PixelFeatures``)."""
SIMILARITY_FEATURES = ("shared", "pixels", "pixel_shapes", "pixel_heights", "pixel_shape_heights")
"""What Eq. 3's similarity compares (``Eq3Config.similarity``; ``feature_sources.EQ3_SIMILARITY_SOURCES``)."""

PLACE_TEMPLATES = ("window", "lifted", "outlined")
"""What Eq. 4's template holds: the whole crop window around the grasp pixel (the paper's), the
pixels that the grasp lifted (``rearrange.modules.correlation.lifted_mask``), or those ringed by bare
table (``rearrange.modules.correlation.outlined_template``)."""

FEATURE_STRIDES = (8, 16, 32)
PIXEL_STRIDES = (2, 4, 8, 16, 32)  # what PixelFeatures may pool over (it has no backbone stages)
"""Heightmap pixels per trunk feature cell: 32 is the paper's (whole backbone); 16 and 8 cut it earlier."""
COLOUR_LEVELS = (2, 3, 4, 5, 6)  # PixelFeatures' colour kernels per RGB axis: 6 gives 216 prototypes, sigma 0.1
PLACE_VALUES = ("eq4", "learned")  # rearrange.modules.place_values.PLACE_VALUE_PARTS
OWN_GOALS = ("best", "uncontested")  # rearrange.modules.own_goals.OWN_GOAL_PARTS
BLOCKER_FRAMES = ("each", "first")  # rearrange.modules.own_goals.UncontestedSimilarity
CLAIMANTS = ("standing", "anywhere")  # rearrange.modules.own_goals.CLAIM_RULES
RIVALS = ("anyone", "preferring")  # rearrange.modules.own_goals.RIVAL_RULES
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


def _pixels_option(name: str, value, allowed, features: str) -> None:
    """An option of Eq. 4's pooled heightmaps: None, or one of ``allowed`` with eq4.features='pixels'."""
    if value is None:
        return
    if isinstance(value, bool) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not supported: allowed {list(allowed)} or None")
    if features != "pixels":
        raise ValueError(f"{name}={value} is for eq4.features='pixels', not {features!r}")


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
class Eq3Config:
    """``model.eq3``: Eq. 3, the current/goal correlation a head subtracts from its features.

    Attributes:
        grasp: Eq. 3 before the GRASP head on/off (the paper's ablation switch; YAML ``on``/``off``).
        push: Eq. 3 before the PUSH head too (off: the paper's PUSH head does not see the goal). On,
            the PUSH head can tell objects already at their goals, which a push would knock away, from
            the rest (this project's lever; docs/ablations.md).
        window: odd window, in feature cells, over which Eq. 3 looks for the best goal match of each
            location (its tolerance to small offsets).
        similarity: one of ``SIMILARITY_FEATURES``, what Eq. 3's similarity s compares
            (``feature_sources.EQ3_SIMILARITY_SOURCES``): ``"shared"``, the trunks' features (the
            paper's); ``"pixels"``, the pooled normalised heightmaps at the trunks' stride
            (``PixelFeatures``), whose current/goal match tells a placed object apart without
            pretrained features; ``"pixel_shapes"``, those times the height profile of the 3 x 3 cells
            around (``HeightProfiles``), so that two objects of one colour but of different shapes do
            not match; ``"pixel_heights"``, the pooled heightmaps with height kernels, so that they
            match only where the heights agree; ``"pixel_shape_heights"``, both. s always scales the
            trunks' features (this project's levers). No weights depend on it.
        uncontested: s is kept only where no other object in view matches the goal there better, by
            more than ``uncontested_margin`` (a cosine of Eq. 4's pooled heightmaps), so that an object
            standing on a look-alike's goal is not taken for placed (``own_goals.UncontestedSimilarity``;
            needs a ``similarity`` other than ``"shared"`` and ``eq4.features="pixels"``; this project's
            lever). No weights depend on them.
        free_goal_claims: with ``uncontested``, an object standing on goal cells is a blocker too where
            a goal that nobody stands on shows it better, by more than ``uncontested_margin``, than
            any object off the goals, and better than the goal under it shows it
            (``own_goals.free_goal_claimants``: the look-alike placed on another's goal is aligned
            with that goal, the owner may not be; its own free goal shows it).
        claimants: which objects a free goal may claim, one of ``CLAIMANTS``
            (``own_goals.CLAIM_RULES``): ``"standing"``, those standing on goal cells (as above);
            ``"anywhere"``, whichever object in view it shows best, by the margin over every other
            (``own_goals.free_goal_owners``: an object beside a look-alike's goal, or across its edge,
            looks placed to Eq. 3's window and stands on no goal cell of its own). Needs
            ``free_goal_claims``. No weights depend on it.
        rivals: which objects may contest the goal window under an object, one of ``RIVALS``
            (``own_goals.RIVAL_RULES``): ``"anyone"``, every object more than half a template away;
            ``"preferring"``, those that no other goal window shows better where they stand
            (``own_goals.preferring_rivals``: a placed object a little off its pose is otherwise
            contested by an object of its height that belongs to another goal). Needs
            ``uncontested``. No weights depend on it.
        blocker_frames: where a decision finds the blockers (and claims), one of ``BLOCKER_FRAMES``:
            ``"each"``, in each of its F frames' own turned view; ``"first"``, in frame 0's, turned
            into the others (needs ``mode="fast"``: quarter-turn frames), a fraction of the cost;
            frames can then differ from ``"each"`` where the candidates' order breaks a tie
            differently. The executed values of training compute each frame's own either way.
    """

    grasp: Switch = True
    push: Switch = False
    window: int = 3
    similarity: str = "shared"
    uncontested: bool = False
    uncontested_margin: float = 0.05
    free_goal_claims: bool = False
    claimants: str = "standing"
    rivals: str = "anyone"
    blocker_frames: str = "each"

    def __post_init__(self) -> None:
        self.grasp = _switch("eq3.grasp", self.grasp)
        self.push = _switch("eq3.push", self.push)
        _odd_positive("eq3.window", self.window)
        _one_of("eq3.similarity", self.similarity, SIMILARITY_FEATURES)
        if not isinstance(self.uncontested, bool):
            raise ValueError(f"eq3.uncontested={self.uncontested!r} must be True or False")
        if self.uncontested and self.similarity == "shared":
            raise ValueError("eq3.uncontested=True needs an eq3.similarity of its own maps, not 'shared'")
        _non_negative_number("eq3.uncontested_margin", self.uncontested_margin)
        if not isinstance(self.free_goal_claims, bool):
            raise ValueError(f"eq3.free_goal_claims={self.free_goal_claims!r} must be True or False")
        if self.free_goal_claims and not self.uncontested:
            raise ValueError("eq3.free_goal_claims=True adds to Eq. 3's blockers: it needs eq3.uncontested=True")
        _one_of("eq3.claimants", self.claimants, CLAIMANTS)
        if self.claimants != "standing" and not self.free_goal_claims:
            raise ValueError(
                f"eq3.claimants={self.claimants!r} says whom free goals claim: it needs eq3.free_goal_claims=True"
            )
        _one_of("eq3.rivals", self.rivals, RIVALS)
        if self.rivals != "anyone" and not self.uncontested:
            raise ValueError(f"eq3.rivals={self.rivals!r} says who contests a goal: it needs eq3.uncontested=True")
        _one_of("eq3.blocker_frames", self.blocker_frames, BLOCKER_FRAMES)


@dataclass
class Eq4Config:
    """``model.eq4``: Eq. 4, the PLACE value: the held object's template matched in the goal, minus
    the occupancy term.

    Attributes:
        occupancy: the occupancy term of Eq. 4 on/off (the paper's ablation switch; YAML ``on``/``off``).
        features: one of ``PLACE_FEATURES``, what the template is matched in
            (``feature_sources.EQ4_FEATURE_SOURCES``). ``"shared"`` (the paper's Fig. 2): the features
            of the trunks that all heads share and train. ``"frozen"``: a frozen copy of the trunks as
            they were initialised (``weights``, or the seeded random initialisation), so that training
            the shared trunks on the GRASP and PUSH losses cannot wear down the template match.
            ``"pixels"``: the normalised colour and depth heightmaps averaged over cells
            (``PixelFeatures``, no parameters). PUSH and GRASP keep the shared trunks in every case.
            Without ImageNet weights, random trunks match far worse than the pixels (docs/reproduction.md).
        pixel_stride: with ``features="pixels"``, heightmap pixels per cell of the pooled heightmaps
            (one of ``PIXEL_STRIDES``); None: ``feature_stride``. Finer cells place more precisely
            (this project's lever; docs/ablations.md); ``crop_cells`` counts these cells.
        colour_levels: with ``features="pixels"``, None (the normalised RGB channels) or one of
            ``COLOUR_LEVELS``: each pixel's colour as its Gaussian-kernel responses to a grid of that
            many prototype levels per RGB axis (``backbones.colour_kernels``), so that two objects of
            close but different colours no longer match as one (this project's lever). No weights
            depend on it.
        height_levels: with ``features="pixels"``, None (the normalised depth channel) or one of
            ``HEIGHT_LEVELS``: each pixel's height as its Gaussian-kernel responses to that many
            prototype heights from 0 to 6 cm (``backbones.height_kernels``), averaged over the cell, so
            that the cosine compares absolute heights and how a cell's pixels split between table and
            object, which the cosine of one depth channel scales away (this project's lever). No
            weights depend on it.
        value: one of ``PLACE_VALUES``, what the PLACE head adds to Eq. 4 under its affine map:
            ``"eq4"`` nothing (the PLACE argmax is Eq. 4's), ``"learned"`` a per-pixel MLP over Eq. 4's
            terms and the heights, trained by the PLACE loss (``place_values.LearnedResidual``; this
            project's lever). Weights depend on it.
        crop_cells: odd side, in cells, of the template cropped around grasp_pixel.
        template: one of ``PLACE_TEMPLATES`` (``place_templates.PLACE_TEMPLATE_PARTS``). ``"window"``
            (the paper's): the whole crop, neighbours inside the window included. ``"lifted"``: only
            the pixels that the grasp emptied (the held object, seen leaving). ``"outlined"``:
            ``"lifted"`` with a one-cell ring of bare table around the object, so that a larger object
            of the same colour does not match as well as the object's own goal (this project's levers).
        occupancy_weight: the weight w of the occupancy term, Q = similarity - w * occupancy (> 0; 1
            is the paper's). Larger, a look-alike's template match no longer outweighs landing on an
            object that is there now or on another object's goal (this project's lever).
        outside_forbidden: the occupancy term counts the cells beyond the heightmap as forbidden
            (off: as free, so that a PLACE half over the workspace's edge looks free; this project's lever).
        occupancy_height: metres above the table from which a heightmap cell counts as occupied.
        occupancy_stride: heightmap pixels per cell of the occupancy grid.
        own_goal_temperature: softmax temperature that locates the held object's own goal (the
            template's best match) so that its goal footprint is not counted as occupied.
        own_goal_dilation: occupancy cells by which that located footprint is grown.
        own_goal: one of ``OWN_GOALS`` (``own_goals.OWN_GOAL_PARTS``), which of the template's matches
            is the held object's own goal: ``"best"``, its best match; ``"uncontested"``, the best of
            ``own_goal_candidates`` matches that no other object in the pre-grasp view matches better
            by more than ``own_goal_margin`` (a cosine), so that a look-alike's goal is not forgiven
            as the held object's (this project's lever). No weights depend on them.
        sub_rotations: odd n >= 1: the template match at orientation k is the best of n template turns
            spread across one step around theta_k (1: the paper's, one turn per orientation), so that a
            goal between two of the R orientations still matches its own object in full where another
            object's outline could match better (this project's lever). No weights depend on it.
    """

    occupancy: Switch = True
    features: str = "shared"
    pixel_stride: Union[int, None] = None
    colour_levels: Union[int, None] = None
    height_levels: Union[int, None] = None
    value: str = "eq4"
    crop_cells: int = 3
    template: str = "window"
    occupancy_weight: float = 1.0
    outside_forbidden: bool = False
    occupancy_height: float = 0.01
    occupancy_stride: int = 4
    own_goal_temperature: float = 0.02
    own_goal_dilation: int = 1
    own_goal: str = "best"
    own_goal_candidates: int = 8
    own_goal_margin: float = 0.05
    sub_rotations: int = 1

    def __post_init__(self) -> None:
        self.occupancy = _switch("eq4.occupancy", self.occupancy)
        _odd_positive("eq4.sub_rotations", self.sub_rotations)
        for name, allowed in (
            ("features", PLACE_FEATURES),
            ("template", PLACE_TEMPLATES),
            ("value", PLACE_VALUES),
            ("own_goal", OWN_GOALS),
        ):
            _one_of(f"eq4.{name}", getattr(self, name), allowed)
        for name, allowed in (
            ("pixel_stride", PIXEL_STRIDES),
            ("colour_levels", COLOUR_LEVELS),
            ("height_levels", HEIGHT_LEVELS),
        ):
            _pixels_option(f"eq4.{name}", getattr(self, name), allowed, self.features)
        _odd_positive("eq4.crop_cells", self.crop_cells)
        _non_negative_number("eq4.occupancy_weight", self.occupancy_weight, strictly=True)
        if self.occupancy_weight != 1.0 and not self.occupancy:
            raise ValueError(
                f"eq4.occupancy_weight={self.occupancy_weight!r} weighs Eq. 4's occupancy term, which "
                "eq4.occupancy='off' leaves out: keep the weight 1.0 or turn the term on"
            )
        if not isinstance(self.outside_forbidden, bool):
            raise ValueError(f"eq4.outside_forbidden={self.outside_forbidden!r} must be True or False")
        _non_negative_number("eq4.occupancy_height", self.occupancy_height)
        _positive_int("eq4.occupancy_stride", self.occupancy_stride)
        _non_negative_number("eq4.own_goal_temperature", self.own_goal_temperature, strictly=True)
        dilation = self.own_goal_dilation
        if isinstance(dilation, bool) or not isinstance(dilation, int) or dilation < 0:
            raise ValueError(f"eq4.own_goal_dilation={dilation!r} must be an integer >= 0")
        _positive_int("eq4.own_goal_candidates", self.own_goal_candidates)
        _non_negative_number("eq4.own_goal_margin", self.own_goal_margin)


SECTIONS = {"eq3": Eq3Config, "eq4": Eq4Config}
"""``QNetConfig``'s nested sections: ``model.eq3``, ``model.eq4``."""

RENAMED_FIELDS = {
    "grasp_correlation": ("eq3", "grasp"),
    "push_correlation": ("eq3", "push"),
    "grasp_similarity_window": ("eq3", "window"),
    "grasp_similarity_features": ("eq3", "similarity"),
    "place_depth_correlation": ("eq4", "occupancy"),
    "place_features": ("eq4", "features"),
    "place_pixel_stride": ("eq4", "pixel_stride"),
    "place_colour_levels": ("eq4", "colour_levels"),
    "place_height_levels": ("eq4", "height_levels"),
    "place_value": ("eq4", "value"),
    "place_crop_cells": ("eq4", "crop_cells"),
    "place_template": ("eq4", "template"),
    "place_occupancy_weight": ("eq4", "occupancy_weight"),
    "place_outside_forbidden": ("eq4", "outside_forbidden"),
    "occupancy_height": ("eq4", "occupancy_height"),
    "occupancy_stride": ("eq4", "occupancy_stride"),
    "goal_match_temperature": ("eq4", "own_goal_temperature"),
    "goal_match_dilation": ("eq4", "own_goal_dilation"),
}
"""The flat names of the fields now in ``model.eq3`` / ``model.eq4`` -> (section, name): saved runs,
policy files, config files and overrides that use them still load (``nest_renamed_fields``)."""


def nest_renamed_fields(values: dict, renamed: dict | None = None, where: str = "model") -> dict:
    """``values`` (a config section's mapping, ``where`` its name) with every old flat name of
    ``renamed`` (old -> (nested section, name); default ``RENAMED_FIELDS``, ``QNetConfig``'s) moved
    into its nested section; a value given under both names is an error."""
    values = dict(values)
    for old, (section, name) in (RENAMED_FIELDS if renamed is None else renamed).items():
        if old not in values:
            continue
        nested = values.get(section) or {}
        if not isinstance(nested, dict):
            raise ValueError(f"{where}.{section} must be a mapping, got {nested!r}")
        if name in nested:
            raise ValueError(f"{where}.{old} and {where}.{section}.{name} are one setting: give it once")
        values[section] = {**nested, name: values.pop(old)}
    return values


def _section(name: str, value):
    """A nested section given as its dataclass or as a mapping (strictly: unknown keys raise)."""
    cls = SECTIONS[name]
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{name}={value!r} must be a mapping of {cls.__name__}'s fields")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown {name} field(s) {unknown}: allowed {sorted(known)}")
    return cls(**value)


@dataclass
class QNetConfig:
    """Everything that defines a ``RearrangeQNet``; Eq. 3's and Eq. 4's settings are its sections
    ``eq3`` (``Eq3Config``) and ``eq4`` (``Eq4Config``), given as those or as mappings.

    Attributes:
        backbone: one of ``BACKBONES``. Two trunks of it (colour, depth) are shared by all heads.
        weights: ``None`` (random init), ``"imagenet"`` (torchvision's ImageNet weights, read from the
            torch hub cache ``$TORCH_HOME/hub/checkpoints``; never downloaded) or a path to a ``.pth``
            state dict of the torchvision classification model.
        freeze_trunks: keep the trunks fixed (no gradient, BatchNorm in eval mode).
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
        centre_correlations: compare centred features (each map minus its per-channel spatial mean) in
            Eq. 3's similarity and Eq. 4's template match, as zero-mean normalised cross-correlation;
            False compares the raw post-ReLU features (see ``rearrange.modules.correlation``).
        eq3: ``Eq3Config``, Eq. 3's switch, window and what its similarity compares.
        eq4: ``Eq4Config``, Eq. 4's switch, template, cells, occupancy term and PLACE value.
        device: where parameters live (``"cpu"``, ``"cuda"``, ``"cuda:1"``, a ``torch.device``).
    """

    backbone: str = "densenet121"
    weights: Union[str, Path, None] = None
    freeze_trunks: bool = False
    feature_stride: int = 32
    num_rotations: int = 16
    mode: str = "faithful"
    fast_frames: int = 4
    head_hidden: int = 64
    head_kernel_size: Union[int, None] = None
    centre_correlations: bool = True
    eq3: Eq3Config = field(default_factory=Eq3Config)
    eq4: Eq4Config = field(default_factory=Eq4Config)
    device: Union[str, torch.device] = "cpu"

    def __post_init__(self) -> None:
        self.eq3 = _section("eq3", self.eq3)
        self.eq4 = _section("eq4", self.eq4)
        self._check_choices()
        self._check_rotations_and_heads()
        if self.eq3.blocker_frames == "first" and self.mode != "fast":
            raise ValueError(
                f"eq3.blocker_frames='first' turns frame 0's blockers into the others by quarter turns: it "
                f"needs mode='fast', not {self.mode!r}"
            )
        if self.eq3.uncontested and self.eq4.features != "pixels":
            raise ValueError(
                f"eq3.uncontested=True matches goal windows back in Eq. 4's pooled heightmaps: it needs "
                f"eq4.features='pixels', not {self.eq4.features!r}"
            )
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
            ("feature_stride", FEATURE_STRIDES),
            ("fast_frames", FAST_FRAMES),
        ):
            _one_of(name, getattr(self, name), allowed)
        if self.weights is not None and not isinstance(self.weights, (str, Path)):
            raise ValueError(f"weights={self.weights!r} must be None, 'imagenet' or a path to a .pth file")
        if not isinstance(self.freeze_trunks, bool):
            raise ValueError(f"freeze_trunks={self.freeze_trunks!r} must be True or False")

    def _check_rotations_and_heads(self) -> None:
        """R, the fast frames that divide it and the heads' sizes."""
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
        if not isinstance(self.centre_correlations, bool):
            raise ValueError(f"centre_correlations={self.centre_correlations!r} must be True or False")

    @property
    def kernel_size(self) -> int:
        """The heads' first-convolution kernel after resolving ``None`` by mode."""
        if self.head_kernel_size is not None:
            return self.head_kernel_size
        return 1 if self.mode == "faithful" else 3

    @classmethod
    def from_dict(cls, values: dict) -> "QNetConfig":
        """Build from a plain mapping (e.g. a YAML section, nested or with the old flat names of
        ``RENAMED_FIELDS``); unknown names raise a ValueError."""
        values = nest_renamed_fields(values)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown QNetConfig field(s) {unknown}: allowed {sorted(known)}")
        return cls(**values)
