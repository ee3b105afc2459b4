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
import warnings
from dataclasses import replace
from pathlib import Path

import torch
from tensordict import TensorDictBase

POLICY_FORMAT = "rearrange-policy-1"
DECISION_KEYS = (
    "policy.skip_tried_radius",
    "policy.goal_match_threshold",
    "policy.goal_match_stride",
    "policy.goal_match_window",
    "model.place_template",
    "model.place_occupancy_weight",
    "model.place_pixel_stride",
    "model.place_colour_levels",
    "model.place_crop_cells",
    "env.tried_put_backs",
)
"""The config values a trained policy may play with other than its run's: no weight depends on them
(Eq. 4 on the pooled heightmaps has none: its cells, template and occupancy weight are free)."""
TRAINED_ENV_FIELDS = (
    "num_rotations",
    "heightmap_pixels",
    "workspace_size",
    "camera_pixels",
    "robot",
    "tried_put_backs",  # what its skip rule reads in put_back_mask
)
"""The ``EnvConfig`` fields that evaluation takes from the run a trained policy comes from: what its
network's inputs and outputs are (the Q maps' rotations and pixels, the heightmaps' scale and
camera), the robot it learned with, and whether the env marks what its skip rule reads."""


def with_decision(config, decision: dict):
    """``config`` (a ``TrainConfig``) with the ``DECISION_KEYS`` of ``decision`` replaced, the whole
    config checked again as a config file's is (types, ranges, combinations):
    ``{"model.place_template": "lifted"}``."""
    from rearrange.training.config import config_from_dict

    unknown = sorted(set(decision) - set(DECISION_KEYS))
    if unknown:
        raise ValueError(f"{unknown} cannot change without retraining: allowed {list(DECISION_KEYS)}")
    data = config.to_dict()
    for key, value in decision.items():
        section, name = key.split(".")
        data[section][name] = value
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
        skip_tried_radius: tuple = (),
    ):
        """``decision``: ``DECISION_KEYS`` to play with instead of the run's (``with_decision``).
        ``skip_tried_radius=(r,)``: deprecated, ``decision={"policy.skip_tried_radius": r}``."""
        if skip_tried_radius:
            warnings.warn(
                "TrainedPolicy(skip_tried_radius=(r,)) is deprecated: give decision={'policy.skip_tried_radius': r}",
                DeprecationWarning,
                stacklevel=2,
            )
            decision = {**(decision or {}), "policy.skip_tried_radius": skip_tried_radius[0]}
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

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        goal = td["goal_depth_heightmap"]
        if self._episode is None or not torch.equal(self._episode, goal):  # a new episode: new goal features
            self.qnet.reset_goal_cache()
            self._episode = goal.clone()
        with torch.no_grad():
            out = self.actor(td.clone().to(self.device))
        td.set("action", out["action"].cpu())
        return td
