"""Training of latent action models: ``train(TrainConfig, LAMConfig)`` and its pieces.

The LAM's batches, loss and validation live in :mod:`latent_gym.training.trainer`; the loop they
run on, shared with policy, decoder and behaviour-cloning training (schedule, optimizer step,
metrics, progress, checkpoints with RNG streams, per-rank seeding, stop signals), in
:mod:`~latent_gym.training.loop`; checkpoint files (safetensors + JSON, no pickles) in
:mod:`~latent_gym.training.trainer_state`; DDP setup for torchrun in
:mod:`~latent_gym.training.distributed`.
"""

from latent_gym.training.config import TrainConfig
from latent_gym.training.loop import Metrics, Schedule, TrainingLoop
from latent_gym.training.trainer import Components, Trainer, TrainResult, learning_rate, train
from latent_gym.training.trainer_state import CheckpointError

__all__ = [
    "CheckpointError",
    "Components",
    "Metrics",
    "Schedule",
    "TrainConfig",
    "TrainResult",
    "Trainer",
    "TrainingLoop",
    "learning_rate",
    "train",
]
