"""Training: the loop, replay, tracking, checkpoints, typed experiment configs."""

from .config import TrainConfig, load_config
from .trainer import Trainer

__all__ = ["TrainConfig", "Trainer", "load_config"]
