"""Load a trained run, or a policy file exported from one, as a greedy policy that acts through the
env's flat action index.

A policy file (``rearrange export RUN --out policy.pt``) holds the trained network alone: its
weights, the run's config (which fixes the network and the env settings it was trained with), the
iteration and where it came from, as tensors and plain data, read with
``torch.load(weights_only=True)`` (loading one runs no code). A few MB, against hundreds for a
checkpoint with its replay buffer.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import torch
from tensordict import TensorDictBase

POLICY_FORMAT = "rearrange-policy-1"
DECISION_KEYS = (
    "policy.skips.tried_radius",
    "policy.skips.goal_match_threshold",
    "policy.skips.goal_match_stride",
    "policy.skips.goal_match_window",
    "model.eq3.similarity",
    "model.eq3.uncontested",
    "model.eq3.uncontested_margin",
    "model.eq3.free_goal_claims",
    "model.eq3.claimants",
    "model.eq3.rivals",
    "model.eq3.blocker_frames",
    "model.eq4.template",
    "model.eq4.occupancy_weight",
    "model.eq4.pixel_stride",
    "model.eq4.colour_levels",
    "model.eq4.height_levels",
    "model.eq4.crop_cells",
    "model.eq4.sub_rotations",
    "model.eq4.own_goal",
    "model.eq4.own_goal_candidates",
    "model.eq4.own_goal_margin",
    "env.tried_put_backs",
)
"""The config values a trained policy may play with other than its run's: no weight depends on them
(Eq. 4 on the pooled heightmaps has none: its cells, template and occupancy weight are free)."""
NETWORK_ENV_FIELDS = ("num_rotations", "heightmap_pixels", "workspace_size", "camera_pixels")
"""The ``EnvConfig`` fields a trained network is built for: its Q maps' rotations and pixels, the
heightmaps' scale and the camera they are made from. An env that differs is refused
(``TrainedPolicy.check_env``), never silently replaced."""
TRAINED_ENV_FIELDS = (*NETWORK_ENV_FIELDS, "tried_put_backs")  # what its skip rule reads in put_back_mask
"""The ``EnvConfig`` fields that evaluation takes from the run a trained policy comes from: the
``NETWORK_ENV_FIELDS`` and whether the env marks what its skip rule reads. The robot is not one of
them: the policy sees heightmaps only and acts through the same action index on either robot
(``TrainedPolicy.trained_robot`` is the one it learned with, the default where none is asked for)."""


def load_policy(source: str | Path, device: str = "auto", decision: dict | None = None) -> "TrainedPolicy":
    """The greedy policy of ``source``: a policy file of ``rearrange export`` (the shipped one,
    ``SHIPPED_POLICY``, included) or a training run's directory (its newest good checkpoint).
    ``decision``: ``DECISION_KEYS`` to play with instead of the run's (``with_decision``).

    >>> policy = load_policy(SHIPPED_POLICY)
    >>> env = policy.make_env(scenario="swap", robot="ur5")   # an env the network fits
    >>> episode = env.rollout(env.config.step_limit, policy, break_when_any_done=True)
    """
    path = Path(source)
    if path.is_dir():
        return TrainedPolicy(path, device=device, decision=decision)
    if path.is_file():
        return TrainedPolicy.from_policy_file(path, device=device, decision=decision)
    raise ValueError(f"{str(path)!r} is neither a policy file (rearrange export) nor a training run's directory")


def with_decision(config, decision: dict):
    """``config`` (a ``TrainConfig``) with the ``DECISION_KEYS`` of ``decision`` replaced, the whole
    config checked again as a config file's is (types, ranges, combinations):
    ``{"model.eq4.template": "lifted"}``."""
    from rearrange.training.config import config_from_dict, current_key

    decision = {current_key(key): value for key, value in decision.items()}
    unknown = sorted(set(decision) - set(DECISION_KEYS))
    if unknown:
        raise ValueError(f"{unknown} cannot change without retraining: allowed {list(DECISION_KEYS)}")
    data = config.to_dict()
    for key, value in decision.items():
        *sections, name = key.split(".")
        values = data
        for section in sections:
            values = values[section]
        values[name] = value
    return config_from_dict(data)


class TrainedPolicy:
    """Greedy (epsilon = 0) actor of a training run's newest good checkpoint (or of a policy file:
    ``TrainedPolicy.from_policy_file``)."""

    def __init__(
        self,
        run_dir: str | Path,
        device: str = "auto",
        checkpoint: str | Path | None = None,
        trust_checkpoint: bool = False,
        decision: dict | None = None,
    ):
        """``decision``: ``DECISION_KEYS`` to play with instead of the run's (``with_decision``)."""
        from rearrange.training.checkpoint import CheckpointManager
        from rearrange.training.config import RESUME_OVERRIDABLE, config_differences, config_from_dict
        from rearrange.training.trainer import resolve_device

        run_dir = Path(run_dir)
        config_file = run_dir / "config.json"
        if not config_file.is_file():
            raise ValueError(f"checkpoint run directory {str(run_dir)!r} has no config.json: not a training run")
        path = Path(checkpoint) if checkpoint else CheckpointManager(run_dir).latest()
        if path is None:
            raise ValueError(f"{str(run_dir)!r} has no usable checkpoint under checkpoints/")
        self.device = resolve_device(device)
        state = CheckpointManager.load_state(path, trust=trust_checkpoint)
        # the network is built from the checkpoint's own config, the one its weights fit
        self.config = config_from_dict(state["config"])
        try:
            on_disk = json.loads(config_file.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{config_file} is not valid JSON ({err})") from None
        differences = config_differences(state["config"], on_disk, allowed=RESUME_OVERRIDABLE)
        if differences:
            raise ValueError(
                f"{config_file} disagrees with its checkpoint {path}: "
                + "; ".join(d.replace(" now", f" in {config_file.name}") for d in differences)
            )
        self._build(state["qnet"], path, state["iteration"], decision or {})

    def _build(self, qnet_state: dict, source, iteration: int, decision: dict) -> None:
        from rearrange.training.trainer import build_actor, build_qnet

        self.config = with_decision(self.config, decision)
        # its weights come from the file: no ImageNet file is needed to rebuild it
        self.qnet = build_qnet(replace(self.config.model, weights=None), self.device)
        self.qnet.load_state_dict(qnet_state)
        self.qnet.eval()
        self.actor = build_actor(self.config, self.qnet, self.device)
        self.checkpoint, self.iteration = source, iteration
        self._episode = None

    @classmethod
    def from_policy_file(cls, path: str | Path, device: str = "auto", decision: dict | None = None) -> "TrainedPolicy":
        """The policy of a file written by ``export_policy`` (``decision`` as ``__init__``)."""
        from rearrange.training.checkpoint import CheckpointError, load_tensors
        from rearrange.training.config import config_from_dict
        from rearrange.training.trainer import resolve_device

        path = Path(path)
        if not path.is_file():
            raise ValueError(f"policy file {str(path)!r} does not exist")
        blob = load_tensors(path)
        if not isinstance(blob, dict) or blob.get("format") != POLICY_FORMAT:
            raise CheckpointError(
                f"{path} is not a rearrange policy file (write one with `rearrange export RUN --out {path.name}`)"
            )
        policy = cls.__new__(cls)
        policy.device = resolve_device(device)
        policy.config = config_from_dict(blob["config"])
        policy._build(blob["qnet"], path, blob["iteration"], decision or {})
        return policy

    def export(self, path: str | Path) -> Path:
        """Write this policy's network and config as a policy file (see the module doc)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().cpu() for k, v in self.qnet.state_dict().items()}
        torch.save(
            {
                "format": POLICY_FORMAT,
                "config": self.config.to_dict(),
                "qnet": state,
                "iteration": int(self.iteration),
                "source": str(self.checkpoint),
            },
            path,
        )
        return path

    def env_overrides(self) -> dict:
        """Env settings the network was trained with, which evaluation must keep: the
        ``TRAINED_ENV_FIELDS`` of its run's env. Read off the saved config, not rebuilt into an
        ``EnvConfig``, whose checks would open the run's scene files, which a user need not have."""
        run_env = {**vars(self.config.env), "num_rotations": self.config.model.num_rotations}
        return {name: run_env[name] for name in TRAINED_ENV_FIELDS}

    @property
    def trained_robot(self) -> str:
        """The robot this policy was trained with (``make_env``'s default robot)."""
        return self.config.env.robot

    def make_env(self, **env_kwargs):
        """A ``RearrangeEnv`` this network fits: ``env_kwargs`` (any ``EnvConfig`` field: robot,
        scenario, num_objects, shapes, seed, ...) over the run's ``env_overrides()``, on the robot it
        was trained with unless ``robot`` is given (and with ``swap``'s and ``clutter``'s object
        counts unless ``num_objects`` is). A ``NETWORK_ENV_FIELDS`` value other than the
        network's is a ``ValueError`` naming both."""
        from rearrange.envs import EnvConfig, RearrangeEnv

        network = self.env_overrides()
        for name in NETWORK_ENV_FIELDS:
            if name in env_kwargs:
                self._require(name, env_kwargs[name])
        defaults = {"robot": self.trained_robot}
        if "scenario" in env_kwargs:
            defaults["num_objects"] = EnvConfig.default_object_count(env_kwargs["scenario"])
        return RearrangeEnv(**{**defaults, **network, **env_kwargs})

    def check_env(self, env) -> None:
        """Refuse (``ValueError``, naming both values) an env whose ``NETWORK_ENV_FIELDS`` differ from
        the network's: its Q maps would index other rotations and pixels than the env decodes."""
        for name in NETWORK_ENV_FIELDS:
            self._require(name, getattr(env.config, name))

    def _require(self, name: str, value) -> None:
        """A ``ValueError`` naming both values unless the env's ``name`` is the network's."""
        trained = self.env_overrides()[name]
        if value != trained:
            raise ValueError(
                f"{name}={value!r} does not fit this policy, whose network was trained with {name}="
                f"{trained!r} ({self.checkpoint}): make its env with policy.make_env(...)"
            )

    def _check_observation(self, td: TensorDictBase) -> None:
        """The env's heightmap size and rotations, as its observation shows them, are the network's."""
        self._require("heightmap_pixels", td["color_heightmap"].shape[-1])
        self._require("num_rotations", td["rotation_mask"].shape[-1])

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        self._check_observation(td)
        goal = td["goal_depth_heightmap"]
        if self._episode is None or not torch.equal(self._episode, goal):  # a new episode: new goal features
            self.qnet.reset_goal_cache()
            self._episode = goal.clone()
        with torch.no_grad():
            out = self.actor(td.clone().to(self.device))
        td.set("action", out["action"].cpu())
        return td
