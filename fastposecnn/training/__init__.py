"""Training of FastPoseCNN: losses, the trainer and its hooks, state and log files, validation."""

from fastposecnn.training.run import train
from fastposecnn.training.divergence import TrainingDiverged
from fastposecnn.training.trainer import Trainer

__all__ = ["train", "Trainer", "TrainingDiverged"]
