"""What RL in a latent action space needs beside the wrappers (used by ``examples/*_latent.py``).

- :mod:`~latent_gym.rl.config`: :class:`LatentRLArgs`, the arguments every latent-space RL
  script shares, and :func:`latent_env_kwargs` (building the tiny pipeline when no LAM and
  decoder are given, through :func:`latent_gym.pipeline.run_pipeline`);
- :mod:`~latent_gym.rl.callbacks`: :class:`SuccessRateCallback` for stable-baselines3;
- :mod:`~latent_gym.rl.evaluation`: :func:`evaluate_success_rate` and :func:`finish_training`;
- :mod:`~latent_gym.rl.plotting`: :func:`save_training_report` (curve PNG + results.json).
"""

from latent_gym.rl.callbacks import SuccessRateCallback
from latent_gym.rl.config import FLAGS, TINY_PIPELINE, LatentRLArgs, latent_env_kwargs
from latent_gym.rl.evaluation import evaluate_success_rate, finish_training
from latent_gym.rl.plotting import save_training_report

__all__ = [
    "FLAGS",
    "TINY_PIPELINE",
    "LatentRLArgs",
    "SuccessRateCallback",
    "evaluate_success_rate",
    "finish_training",
    "latent_env_kwargs",
    "save_training_report",
]
