"""Training of latent action models: ``train(TrainConfig, LAMConfig)`` and its pieces.

The loop lives in :mod:`latent_gym.training.trainer`; checkpoints (safetensors + JSON, no
pickles) in :mod:`~latent_gym.training.checkpointing`; DDP setup for torchrun in
:mod:`~latent_gym.training.distributed`.
"""

from latent_gym.training.checkpointing import CheckpointError
from latent_gym.training.config import TrainConfig
from latent_gym.training.trainer import Components, Trainer, TrainResult, learning_rate, train

__all__ = ["CheckpointError", "Components", "TrainConfig", "TrainResult", "Trainer", "learning_rate", "train"]
