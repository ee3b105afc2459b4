"""Shared by the training tests: the CPU config and the overrides that make a run cheap."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CPU_YAML = ROOT / "experiments" / "cpu.yaml"
# many iterations and checkpoints, not a good policy: shrink what costs time
SMALL = [
    "env.num_objects=2",
    "env.heightmap_pixels=64",
    "model.num_rotations=4",
    "model.fast_frames=1",
    "replay.batch_size=2",
    "logging.wandb=disabled",
    "logging.log_every=1",
]
