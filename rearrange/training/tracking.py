"""Run tracking: wandb through TorchRL's ``WandbLogger`` (offline unless asked otherwise), the same
scalars in ``metrics.csv`` in the run directory, and Q-map images as PNG files."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np


class RunLogger:
    """Scalars -> wandb + CSV; images -> wandb + ``images/``. ``mode``: offline | online | disabled."""

    def __init__(self, run_dir: Path, name: str, project: str, mode: str, config: dict, resume_from: int | None):
        self.run_dir = Path(run_dir)
        self.csv_path = self.run_dir / "metrics.csv"
        (self.run_dir / "images").mkdir(parents=True, exist_ok=True)
        if resume_from is not None:
            self._truncate_csv(resume_from)
        self.wandb = None
        if mode != "disabled":
            from torchrl.record.loggers.wandb import WandbLogger

            id_file = self.run_dir / "wandb_id.txt"
            run_id = id_file.read_text().strip() if id_file.exists() else None
            if mode == "offline":
                os.environ.setdefault("WANDB_MODE", "offline")
            self.wandb = WandbLogger(
                exp_name=name,
                offline=(mode == "offline"),
                save_dir=str(self.run_dir),
                project=project,
                id=run_id,
                resume="allow",
                log_env_packages=False,
            )
            id_file.write_text(self.wandb.experiment.id)
            if resume_from is None:
                self.wandb.log_hparams(config)

    def _truncate_csv(self, iteration: int):
        """Drop rows logged after the checkpoint we resume from (the killed run logged them)."""
        if not self.csv_path.exists():
            return
        with open(self.csv_path, newline="") as f:
            rows = list(csv.DictReader(f))
            fieldnames = rows[0].keys() if rows else None
        if fieldnames is None:
            return
        keep = [r for r in rows if int(float(r["iteration"])) <= iteration]
        with open(self.csv_path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(fieldnames))
            writer.writeheader()
            writer.writerows(keep)

    def log_scalars(self, iteration: int, scalars: dict):
        row = {"iteration": iteration, **{k: (None if v is None else float(v)) for k, v in scalars.items()}}
        if self.wandb is not None:
            # one call per iteration: TorchRL's log_scalar advances wandb's step once per key, after
            # which an image logged at the iteration's step would be dropped as "in the past"
            self.wandb.log_metrics({k: v for k, v in row.items() if k != "iteration" and v is not None}, step=iteration)
        new = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))  # the trainer logs a fixed set of keys
            if new:
                writer.writeheader()
            writer.writerow(row)

    def log_image(self, iteration: int, name: str, image: np.ndarray):
        from PIL import Image

        path = self.run_dir / "images" / f"{name}_{iteration:07d}.png"
        Image.fromarray(image).save(path)
        if self.wandb is not None:
            import wandb

            self.wandb.log_metrics({name: wandb.Image(image)}, step=iteration)

    def close(self):
        if self.wandb is not None:
            self.wandb.experiment.finish()
