"""Load a trained run as a greedy policy that acts through the env's flat action index."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import torch
from tensordict import TensorDictBase


class TrainedPolicy:
    """Greedy (epsilon = 0) actor of a training run's newest good checkpoint."""

    def __init__(self, run_dir: str | Path, device: str = "auto", checkpoint: str | Path | None = None,
                 trust_checkpoint: bool = False):
        from rearrange.modules import RearrangeActor
        from rearrange.training.checkpoint import CheckpointManager
        from rearrange.training.config import RESUME_OVERRIDABLE, config_differences, config_from_dict
        from rearrange.training.trainer import build_qnet, resolve_device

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
            raise ValueError(f"{config_file} disagrees with its checkpoint {path}: "
                             + "; ".join(d.replace(" now", f" in {config_file.name}") for d in differences))
        # its weights come from the checkpoint: no ImageNet file is needed to rebuild it
        self.qnet = build_qnet(replace(self.config.model, weights=None), self.device)
        self.qnet.load_state_dict(state["qnet"])
        self.qnet.eval()
        p = self.config.env.heightmap_pixels
        self.actor = RearrangeActor(self.qnet, (p, p), rotation_mask_key="rotation_mask", device=self.device)
        self.checkpoint, self.iteration = path, state["iteration"]
        self._episode = None

    def env_overrides(self) -> dict:
        """Env settings the network was trained with, which evaluation must keep."""
        e = self.config.env
        return dict(num_rotations=self.config.model.num_rotations, heightmap_pixels=e.heightmap_pixels,
                    workspace_size=e.workspace_size, camera_pixels=e.camera_pixels, robot=e.robot)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        goal = td["goal_depth_heightmap"]
        if self._episode is None or not torch.equal(self._episode, goal):  # a new episode: new goal features
            self.qnet.reset_goal_cache()
            self._episode = goal.clone()
        with torch.no_grad():
            out = self.actor(td.clone().to(self.device))
        td.set("action", out["action"].cpu())
        return td
