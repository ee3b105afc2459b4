"""Which policy to play, as plain data: the one description that the CLI, the episode loop and the
worker processes of a parallel evaluation all build their policy from.

A ``PolicySpec`` is picklable (paths and names, no weights), so a worker process opens the same
policy as the main process; ``PolicySpec.open()`` loads it once per process and
``OpenPolicy.for_env(env)`` binds it to an env (the oracle reads the env's privileged state; a
trained network ignores the env).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

POLICY_NAMES = ("oracle", "random", "shipped")
"""The named policies: the privileged oracle, a random legal one, and the shipped learned policy
(``rearrange.policies.shipped``: ``name="shipped"`` is ``policy_file=SHIPPED_POLICY``)."""


DESCRIBED_DECISION_KEYS = (
    "policy.skips.tried_radius",
    "policy.skips.goal_match_threshold",
    "policy.skips.goal_match_stride",
    "policy.skips.goal_match_window",
    "model.eq4.template",
    "model.eq4.occupancy_weight",
    "env.tried_put_backs",
)
"""The decision keys that ``OpenPolicy.identity`` describes by what they make the policy do (skipping
tried actions, Eq. 4's template, ...); it lists every other one given by its value, so that a resumed
evaluation never mixes two ways of playing."""


@dataclass(frozen=True)
class PolicySpec:
    """``name`` ('oracle', 'random' or 'shipped'), unless ``checkpoint`` (a run directory) or
    ``policy_file`` (of ``rearrange export``) is given; ``seed`` seeds the random policy.
    ``decision_overrides``: ((key, value), ...) of ``DECISION_KEYS`` that a trained policy plays with
    instead of its run's (``--decision KEY=VALUE``, e.g. ``("model.eq4.template", "lifted")`` or
    ``("policy.skips.tried_radius", None)``); the run's config checks the values as a config file's."""

    name: str = "oracle"
    checkpoint: str | None = None
    policy_file: str | None = None
    device: str = "auto"
    trust_checkpoint: bool = False
    seed: int = 0
    decision_overrides: tuple = ()

    def __post_init__(self):
        if self.checkpoint and self.policy_file:
            raise ValueError("give --checkpoint RUN_DIR or --policy-file FILE, not both")
        if self.name == "shipped" and not (self.checkpoint or self.policy_file):
            from .shipped import shipped_policy

            object.__setattr__(self, "policy_file", str(shipped_policy()))
        if not (self.checkpoint or self.policy_file) and self.name not in POLICY_NAMES:
            raise ValueError(f"policy {self.name!r} is unknown: choose one of {', '.join(POLICY_NAMES)}")
        from rearrange.training.config import current_key

        from .checkpoint import DECISION_KEYS

        # an old flat key (model.place_template) plays as its key now (model.eq4.template)
        object.__setattr__(
            self, "decision_overrides", tuple((current_key(key), value) for key, value in self.decision_overrides)
        )
        for key, _ in self.decision_overrides:
            if key not in DECISION_KEYS:
                raise ValueError(f"--decision {key}: not a decision key; allowed {list(DECISION_KEYS)}")
        if len(dict(self.decision_overrides)) != len(self.decision_overrides):
            raise ValueError(f"a decision key is given twice in {self.decision_overrides}")
        if self.decision_overrides and not self.trained:
            given = ", ".join(f"{key}={value!r}" for key, value in self.decision_overrides)
            raise ValueError(
                f"{given} is for a trained policy (--checkpoint or --policy-file), not the {self.name} policy"
            )

    def decision(self) -> dict:
        """The decision keys given, as the config values they replace in the trained policy's run
        (``TrainedPolicy``'s ``decision``)."""
        return dict(self.decision_overrides)

    @property
    def trained(self) -> bool:
        return bool(self.checkpoint or self.policy_file)

    def open(self) -> "OpenPolicy":
        """Load the policy (a trained network once; the oracle and the random policy per env)."""
        if not self.trained:
            return OpenPolicy(self.name, {}, self.name, lambda env: _scripted(self.name, env, self.seed))
        from .checkpoint import TrainedPolicy, load_policy
        from .shipped import policy_card

        options = dict(device=self.device, decision=self.decision())
        card = None
        if self.checkpoint:
            trained = TrainedPolicy(self.checkpoint, trust_checkpoint=self.trust_checkpoint, **options)
            label = f"checkpoint {Path(self.checkpoint).name}"
        else:
            trained = load_policy(self.policy_file, **options)
            kind = "shipped policy" if self.name == "shipped" else "policy file"
            label = f"{kind} {Path(self.policy_file).name}"
            card = policy_card(self.policy_file)
        if self.decision().get("env.tried_put_backs") and trained.config.policy.skips.tried_radius is None:
            raise ValueError(
                "env.tried_put_backs=true changes nothing for a policy that skips no tried actions "
                f"({trained.checkpoint} has policy.skips.tried_radius=None): give --decision policy.skips.tried_radius=M too"
            )
        cells_given = {"policy.skips.goal_match_stride", "policy.skips.goal_match_window"} & set(self.decision())
        if cells_given and trained.config.policy.skips.goal_match_threshold is None:
            raise ValueError(
                f"{sorted(cells_given)} change nothing for a policy that skips no GRASPs where the goal matches "
                f"({trained.checkpoint} has policy.skips.goal_match_threshold=None): give policy.skips.goal_match_threshold too"
            )
        identity = f"{trained.checkpoint} (iteration {trained.iteration})"
        if trained.config.policy.skips.tried_radius is not None:
            identity += f", skipping tried actions within {trained.config.policy.skips.tried_radius} m"
        if trained.config.model.eq4.template != "window":
            identity += f", Eq. 4 template {trained.config.model.eq4.template!r}"
        if trained.config.model.eq4.occupancy_weight != 1.0:
            identity += f", Eq. 4 occupancy weight {trained.config.model.eq4.occupancy_weight:g}"
        if trained.config.env.tried_put_backs and trained.config.policy.skips.tried_radius is not None:
            identity += ", put-back footprints skipped"
        match = trained.config.policy.goal_match(trained.config.model)
        if match is not None:
            identity += (
                f", GRASPs skipped where the goal matches (s >= {match.threshold:g} in {match.pixels.stride}-pixel "
                f"cells, window {match.window})"
            )
        others = [(key, value) for key, value in self.decision_overrides if key not in DESCRIBED_DECISION_KEYS]
        if others:
            identity += ", with " + ", ".join(f"{key}={value!r}" for key, value in others)
        return OpenPolicy(label, trained.env_overrides(), identity, _checked(trained), trained.trained_robot, card)


@dataclass
class OpenPolicy:
    """A loaded policy: its ``label`` for reports, the env settings it needs (``env_overrides``: a
    network keeps the settings it was trained with), an ``identity`` that names exactly which
    weights play (a resumed evaluation checks it), ``for_env(env)`` -> a callable on TensorDicts,
    the robot it was trained with and a policy file's card."""

    label: str
    env_overrides: dict
    identity: str
    for_env: Callable
    trained_robot: str | None = None  # the robot a trained policy learned with; None: a scripted one
    card: dict | None = None  # a policy file's card (rearrange.policies.shipped.policy_card)


def _checked(trained) -> Callable:
    """``for_env`` of a trained policy: the env must fit its network (``TrainedPolicy.check_env``);
    ``for_env(None)`` is the policy itself, with no env to check."""

    def for_env(env):
        if env is not None:
            trained.check_env(env)
        return trained

    return for_env


def _scripted(name: str, env, seed: int):
    from .oracle import OraclePolicy, RandomLegalPolicy

    return OraclePolicy(env) if name == "oracle" else RandomLegalPolicy(env, seed=seed)
