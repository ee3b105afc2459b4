"""Typed, validated experiment configuration (YAML files in ``experiments/``).

A config file holds the sections of ``TrainConfig``. ``base: other.yaml`` inherits another file
(relative path) and overrides only what it names; command-line overrides ``section.key=value``
(values parsed as YAML) come last. Every unknown or ill-typed key is an error that names it and
says what is allowed: nothing is silently ignored.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, Union

import torch
import yaml

from rearrange.envs.config import EnvConfig
from rearrange.modules.actor import GoalMatch
from rearrange.modules.config import PIXEL_STRIDES, RENAMED_FIELDS, QNetConfig, nest_renamed_fields

RUN_NAME = re.compile(r"[A-Za-z0-9_.-]+")


def _at_least(section: str, obj, minimum, *names):
    for name in names:
        value = getattr(obj, name)
        if not value >= minimum:  # also refuses NaN
            raise ValueError(f"{section}{name}={value!r} must be >= {minimum}")


def _probability(section: str, obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{section}{name}={value!r} must be in [0, 1]")


# EnvConfig's fields that a run sets elsewhere: the env's scenario seeds come from the run's ``seed``
# (per worker and episode), its rotations are the network's (``model.num_rotations``)
ENV_FIELDS_SET_ELSEWHERE = ("seed", "num_rotations")


def _env_section() -> type:
    """``EnvSection``, made from ``EnvConfig``'s fields (names, types, defaults) but
    ``ENV_FIELDS_SET_ELSEWHERE``, so that the env's knobs are written in one place."""
    hints = typing.get_type_hints(EnvConfig)
    specs = [
        (
            f.name,
            hints[f.name],
            field(default=f.default) if f.default_factory is MISSING else field(default_factory=f.default_factory),
        )
        for f in fields(EnvConfig)
        if f.name not in ENV_FIELDS_SET_ELSEWHERE
    ]
    doc = (
        "The training environment: ``EnvConfig``'s fields, types and defaults but ``seed`` and "
        "``num_rotations`` (``ENV_FIELDS_SET_ELSEWHERE``). ``TrainConfig.env_config`` builds the ``EnvConfig``."
    )
    section = dataclasses.make_dataclass("EnvSection", specs, namespace={"__doc__": doc})
    section.__module__ = __name__  # pickled and named as rearrange.training.config.EnvSection
    return section


EnvSection = _env_section()


@dataclass
class OptimSection:
    name: Literal["sgd", "adam"] = "sgd"  # VPG: SGD with momentum
    lr: float = 1e-4
    momentum: float = 0.9
    weight_decay: float = 2e-5

    def __post_init__(self):
        if not self.lr > 0:
            raise ValueError(f"optim.lr={self.lr!r} must be > 0")
        if not 0.0 <= self.momentum < 1.0:
            raise ValueError(f"optim.momentum={self.momentum!r} must be in [0, 1)")
        _at_least("optim.", self, 0.0, "weight_decay")


@dataclass
class ReplaySection:
    capacity: int = 5000  # transitions kept (stored compactly: uint8 colour, float16 depth)
    batch_size: int = 2  # the newest transition plus (batch_size - 1) prioritized replays, as VPG
    alpha: float = 0.6  # prioritization exponent (0: uniform)
    beta: float = 0.4  # importance-sampling correction
    # copies of each GRASP stored with an earlier scene of its episode as the goal (rearrange.training.hindsight);
    # 0: off (the paper)
    hindsight_grasps: int = 0
    # a second copy of each PLACE with the scene it produced as the goal (rearrange.training.hindsight); off: the paper
    hindsight_places: bool = False

    def __post_init__(self):
        _at_least("replay.", self, 1, "capacity", "batch_size")
        _at_least("replay.", self, 0, "hindsight_grasps")
        if not isinstance(self.hindsight_places, bool):
            raise ValueError(f"replay.hindsight_places={self.hindsight_places!r} must be true or false")
        _probability("replay.", self, "alpha", "beta")


@dataclass
class ExplorationSection:
    eps_init: float = 0.5  # VPG anneals epsilon from 0.5
    eps_end: float = 0.1
    anneal_iterations: int = 2000

    def __post_init__(self):
        _probability("exploration.", self, "eps_init", "eps_end")
        _at_least("exploration.", self, 1, "anneal_iterations")


@dataclass
class SkipsSection:
    """``policy.skips``: the actions the actor does not take (``RearrangeActor``'s skip rules); each
    None: off (the paper)."""

    # skip repeats of the env's ``tried_actions`` within this radius (m), and GRASPs on its ``put_back_mask``
    tried_radius: Union[float, None] = None
    # skip GRASPs where Eq. 3's similarity of the pooled heightmaps (current vs goal) is at least this,
    # in (0, 1] (``rearrange.modules.GoalMatch``)
    goal_match_threshold: Union[float, None] = None
    # the cells (pixels) and the window (cells, odd) of that similarity; None: Eq. 3's own
    # (model.feature_stride, model.eq3.window)
    goal_match_stride: Union[int, None] = None
    goal_match_window: Union[int, None] = None

    def __post_init__(self):
        if self.tried_radius is not None:
            _at_least("policy.skips.", self, 0.0, "tried_radius")
        t = self.goal_match_threshold
        if t is not None and not 0.0 < t <= 1.0:
            raise ValueError(f"policy.skips.goal_match_threshold={t!r} must be in (0, 1] or null (off)")
        if self.goal_match_stride is not None and self.goal_match_stride not in PIXEL_STRIDES:
            raise ValueError(
                f"policy.skips.goal_match_stride={self.goal_match_stride!r} is not allowed: "
                f"one of {list(PIXEL_STRIDES)} or null"
            )
        w = self.goal_match_window
        if w is not None and not (w >= 1 and w % 2 == 1):
            raise ValueError(f"policy.skips.goal_match_window={w!r} must be an odd number of cells >= 1, or null")


@dataclass
class PolicySection:
    """How the Q maps become actions, in training and in evaluation (``RearrangeActor``)."""

    skips: SkipsSection = field(default_factory=SkipsSection)

    def goal_match(self, model: QNetConfig) -> GoalMatch | None:
        """The actor's ``GoalMatch`` (None: off), with Eq. 3's cells and window of ``model`` (a
        ``QNetConfig``) where ``skips`` gives none."""
        skips = self.skips
        if skips.goal_match_threshold is None:
            return None
        stride = model.feature_stride if skips.goal_match_stride is None else skips.goal_match_stride
        window = model.eq3.window if skips.goal_match_window is None else skips.goal_match_window
        return GoalMatch(skips.goal_match_threshold, stride, window)

    def skip_radius_pixels(self, workspace_size: float, heightmap_pixels: int) -> float | None:
        """``skips.tried_radius`` in heightmap pixels (None: off)."""
        if self.skips.tried_radius is None:
            return None
        return self.skips.tried_radius * heightmap_pixels / workspace_size


RENAMED_IN_SECTIONS = {
    "model": RENAMED_FIELDS,
    "policy": {
        "skip_tried_radius": ("skips", "tried_radius"),
        **{name: ("skips", name) for name in ("goal_match_threshold", "goal_match_stride", "goal_match_window")},
    },
}
"""Per section, its old flat field names -> (nested section, name) (``nest_renamed_fields``)."""

RENAMED_KEYS = {
    f"{section}.{old}": f"{section}.{nested}.{name}"
    for section, renamed in RENAMED_IN_SECTIONS.items()
    for old, (nested, name) in renamed.items()
}
"""Old flat ``section.key`` -> its key now: config files, overrides, ``--decision``, saved runs and
policy files that use an old name still load (``with_current_keys``, ``current_key``)."""


def current_key(dotted: str) -> str:
    """``"model.place_template"`` -> ``"model.eq4.template"``; a current key comes back as it is."""
    return RENAMED_KEYS.get(dotted, dotted)


def with_current_keys(data: dict) -> dict:
    """A config mapping (``TrainConfig``'s sections) with every old key of ``RENAMED_KEYS`` moved to
    its key now; one setting given under both names is an error."""
    data = dict(data)
    for section, renamed in RENAMED_IN_SECTIONS.items():
        if isinstance(data.get(section), dict):
            data[section] = nest_renamed_fields(data[section], renamed, section)
    return data


@dataclass
class LossSection:
    symmetric_grasp: bool = True
    gamma: float = 0.0  # 0: labels are the immediate reward (the paper); > 0: TD(0) with a target net
    target_update: Literal["soft", "hard"] = "soft"
    tau: float = 0.01  # SoftUpdate rate
    hard_update_every: int = 100

    def __post_init__(self):
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"loss.gamma={self.gamma!r} must be in [0, 1)")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"loss.tau={self.tau!r} must be in (0, 1]")
        _at_least("loss.", self, 1, "hard_update_every")


@dataclass
class CollectionSection:
    """Where training's transitions come from (``rearrange.training.collection``).

    ``workers: 1`` (the default) steps one simulator in the training process, and a resumed run
    continues exactly. ``workers: N > 1`` collects from N simulator processes through TorchRL's
    collectors (``backend: process``, this machine; ``backend: ray``, Ray actors on the cluster at
    ``ray_address``, None: a local one), learning one gradient step per collected transition as one
    worker does; the workers' policy copies receive the learner's weights (and epsilon) every
    ``sync_every`` transitions."""

    workers: int = 1
    backend: Literal["process", "ray"] = "process"
    ray_address: Union[str, None] = None
    # a sync copies both trunks' weights to every worker, which then recomputes its cached goal
    # features: every 10 transitions it cost the learner a fifth of its rate (docs/scaling.md)
    sync_every: int = 100

    def __post_init__(self):
        _at_least("collection.", self, 1, "workers", "sync_every")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError(
                f"collection.ray_address={self.ray_address!r} is only read with collection.backend='ray' "
                f"(backend is {self.backend!r})"
            )


@dataclass
class LoggingSection:
    wandb: Literal["offline", "online", "disabled"] = "offline"
    project: str = "rearrange"
    window: int = 100  # moving window (iterations) of the success-rate curves
    log_every: int = 10
    image_every: int = 200

    def __post_init__(self):
        _at_least("logging.", self, 1, "window", "log_every", "image_every")


@dataclass
class TrainConfig:
    name: str = "run"
    iterations: int = 3000  # one primitive per iteration
    seed: int = 0
    device: str = "auto"  # 'auto': CUDA when present, else CPU
    num_threads: Union[int, None] = None  # torch CPU threads (None: torch's default); 1 beside other jobs
    checkpoint_every: int = 100
    keep_checkpoints: int = 3
    env: EnvSection = field(default_factory=EnvSection)
    model: QNetConfig = field(default_factory=QNetConfig)
    optim: OptimSection = field(default_factory=OptimSection)
    replay: ReplaySection = field(default_factory=ReplaySection)
    exploration: ExplorationSection = field(default_factory=ExplorationSection)
    policy: PolicySection = field(default_factory=PolicySection)
    loss: LossSection = field(default_factory=LossSection)
    collection: CollectionSection = field(default_factory=CollectionSection)
    logging: LoggingSection = field(default_factory=LoggingSection)

    def __post_init__(self):
        if not isinstance(self.name, str) or not RUN_NAME.fullmatch(self.name) or self.name in (".", ".."):
            raise ValueError(
                f"name={self.name!r} must be a single path component of letters, digits, '.', '_' "
                f"or '-' (it names the directory runs/NAME)"
            )
        _at_least("", self, 1, "iterations", "checkpoint_every", "keep_checkpoints")
        _at_least("", self, 0, "seed")
        if self.num_threads is not None:
            _at_least("", self, 1, "num_threads")
        if self.device != "auto":
            try:
                torch.device(self.device)
            except (RuntimeError, TypeError):
                raise ValueError(
                    f"device={self.device!r} is not a torch device: 'auto', 'cpu', 'cuda' or 'cuda:N'"
                ) from None
        if self.replay.capacity < self.replay.batch_size:
            raise ValueError(
                f"replay.batch_size={self.replay.batch_size} must be in [1, replay.capacity={self.replay.capacity}]"
            )
        if self.replay.hindsight_places and self.collection.workers > 1:
            raise ValueError(
                f"replay.hindsight_places=true needs collection.workers=1 (the learner follows one episode's "
                f"GRASP to its PLACE; workers={self.collection.workers})"
            )
        if self.replay.hindsight_grasps and self.collection.workers > 1:
            raise ValueError(
                f"replay.hindsight_grasps={self.replay.hindsight_grasps} needs collection.workers=1 (the "
                f"learner keeps the scenes of one episode at a time; workers={self.collection.workers})"
            )
        if self.model.num_rotations % 2 and self.loss.symmetric_grasp:
            raise ValueError("loss.symmetric_grasp needs an even model.num_rotations")
        self._check_held_out()
        self.env_config(seed=0)  # the env's own checks (robot, object counts, ...), before anything is built

    def _check_held_out(self) -> None:
        """Training draws only the training families, and never a held-out appearance: the test and
        development families and ``palette:tab10`` are for evaluation."""
        from rearrange.envs.appearance import HELD_OUT_APPEARANCES
        from rearrange.envs.objects import TRAIN_FAMILIES

        if self.env.shapes != "train" and self.env.shapes not in TRAIN_FAMILIES:
            raise ValueError(
                f"env.shapes={self.env.shapes!r}: training draws the training families only, "
                f"'train' or one of {', '.join(TRAIN_FAMILIES)} (the test and dev families are held out)"
            )
        if self.env.appearance in HELD_OUT_APPEARANCES:
            raise ValueError(
                f"env.appearance={self.env.appearance!r} is held out from training "
                f"({', '.join(HELD_OUT_APPEARANCES)}): evaluate with it, train with another"
            )

    def env_config(self, seed: int, **overrides):
        """The ``EnvConfig`` of this run's training env (scenario seed ``seed``)."""
        # EnvSection is EnvConfig without the two fields that come from elsewhere in the run's config
        kwargs = {f.name: getattr(self.env, f.name) for f in fields(EnvSection)}
        kwargs.update(seed=seed, num_rotations=self.model.num_rotations)
        kwargs.update(overrides)
        return EnvConfig(**kwargs)

    def to_dict(self) -> dict:
        return _to_plain(self)


def _to_plain(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "type") and obj.__class__.__name__ == "device":
        return str(obj)
    return obj


def _check_number(path: str, value, annotation):
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (annotation is int and isinstance(value, float))
    ):
        raise ValueError(f"{path}={value!r} must be {'an integer' if annotation is int else 'a number'}")
    if annotation is float:
        if not math.isfinite(value):
            raise ValueError(f"{path}={value!r} must be a finite number")
        return float(value)
    return value


_PLAIN_TYPES = {bool: "true or false", str: "a string", type(None): "null"}


def _check_plain(path: str, value, annotation):
    """``value`` of a bool, str or None annotation."""
    fits = value is None if annotation is type(None) else isinstance(value, annotation)
    if not fits:
        raise ValueError(
            f"{path}={value!r}"
            + (
                ": expected null"
                if value is not None and annotation is type(None)
                else f" must be {_PLAIN_TYPES[annotation]}"
            )
        )
    return value


def _check_type(path: str, value, annotation):
    """Raise ValueError unless ``value`` fits the (simple) type ``annotation``."""
    origin = typing.get_origin(annotation)
    if annotation is Any:
        return value
    if origin is tuple and typing.get_args(annotation) == (str, Ellipsis):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ValueError(f"{path}={value!r} must be a list of strings")
        return tuple(value)
    if origin is Literal:
        if value not in typing.get_args(annotation):
            raise ValueError(f"{path}={value!r} is not allowed: choose one of {list(typing.get_args(annotation))}")
        return value
    if origin in (Union, types.UnionType):
        for option in typing.get_args(annotation):
            try:
                return _check_type(path, value, option)
            except ValueError:
                pass
        raise ValueError(f"{path}={value!r} has the wrong type: expected {annotation}")
    if annotation in (float, int):
        return _check_number(path, value, annotation)
    if annotation in _PLAIN_TYPES:
        return _check_plain(path, value, annotation)
    if isinstance(annotation, type) and isinstance(value, annotation):
        return value
    raise ValueError(f"{path}={value!r} has the wrong type: expected {getattr(annotation, '__name__', annotation)}")


def build_section(cls, values: dict | None, path: str = ""):
    """Build dataclass ``cls`` from a mapping, strictly: unknown keys and bad types raise."""
    values = values or {}
    if not isinstance(values, dict):
        raise ValueError(f"{path or 'config'} must be a mapping, got {values!r}")
    if cls is QNetConfig:
        return QNetConfig.from_dict(values)
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        where = f" in {path}" if path else ""
        raise ValueError(f"unknown key(s) {unknown}{where}: allowed {sorted(known)}")
    kwargs = {}
    for name, value in values.items():
        sub = f"{path}.{name}" if path else name
        annotation = hints[name]
        if dataclasses.is_dataclass(annotation):
            kwargs[name] = build_section(annotation, value, sub)
        else:
            kwargs[name] = _check_type(sub, value, annotation)
    return cls(**kwargs)


def _deep_merge(base: dict, update: dict) -> dict:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def read_yaml(path: str | Path, what: str = "config file"):
    """Parse a YAML file; a missing file or malformed YAML is a ValueError naming file and line."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} does not exist")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ValueError(f"{path}: malformed YAML{where}: {problem}") from None


def read_yaml_with_bases(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict:
    path = Path(path)
    if path.resolve() in _chain:
        cycle = " -> ".join(str(p) for p in (*_chain, path.resolve()))
        raise ValueError(f"config 'base:' cycle: {cycle}")
    data = read_yaml(path) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a config file must be a mapping of sections")
    data = with_current_keys(data)
    base = data.pop("base", None)
    if base is not None:
        if not isinstance(base, str):
            raise ValueError(f"{path}: base={base!r} must be the path of another config file")
        data = _deep_merge(read_yaml_with_bases(path.parent / base, (*_chain, path.resolve())), data)
    return data


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """``["model.backbone=resnet50", "iterations=200"]`` -> merged into ``data``."""
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override {item!r} must look like section.key=value")
        dotted, raw = item.split("=", 1)
        keys = current_key(dotted.strip()).split(".")
        if not all(keys):
            raise ValueError(f"override {item!r}: {dotted!r} is not a dotted key like section.key")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"override {item!r}: the value {raw!r} is not valid YAML") from None
        update = value
        for key in reversed(keys):
            update = {key: update}
        data = _deep_merge(data, update)
    return data


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> TrainConfig:
    data = read_yaml_with_bases(path) if path is not None else {}
    data = apply_overrides(data, overrides or [])
    return build_section(TrainConfig, data)


def config_from_dict(data: dict) -> TrainConfig:
    """A ``TrainConfig`` from a mapping (a saved run's ``config.json``, a policy file's config), old
    flat keys included (``RENAMED_KEYS``)."""
    return build_section(TrainConfig, with_current_keys(data))


# what `rearrange train --resume RUN key=value` may change: how long and how the run goes on, never
# what it learns (sections: every key inside them)
# (``collection`` changes how transitions are gathered: a run may continue on more or fewer workers)
RESUME_OVERRIDABLE = (
    "iterations",
    "num_threads",
    "device",
    "checkpoint_every",
    "keep_checkpoints",
    "collection",
    "logging",
)


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:  # a tuple saved as JSON comes back a list: compare them as lists
            out[f"{prefix}{key}"] = list(value) if isinstance(value, tuple) else value
    return out


def flat_differences(a: dict, b: dict) -> list[tuple[str, Any, Any]]:
    """``[("model.backbone", "resnet18", "resnet50"), ...]``: every ``section.key`` whose value
    differs between two config dicts, sorted (a key one of them lacks has the value None there)."""
    a, b = _flatten(a), _flatten(b)
    return [(key, a.get(key), b.get(key)) for key in sorted(set(a) | set(b)) if a.get(key) != b.get(key)]


def config_differences(saved: dict, new: dict, allowed: tuple[str, ...] = RESUME_OVERRIDABLE) -> list[str]:
    """``["model.backbone: 'resnet18' in the checkpoint, 'resnet50' now", ...]`` for every key that
    differs between two config dicts, outside the ``allowed`` keys and sections."""
    return [
        f"{key}: {old!r} in the checkpoint, {new_value!r} now"
        for key, old, new_value in flat_differences(with_current_keys(saved), with_current_keys(new))
        if key.split(".")[0] not in allowed
    ]
