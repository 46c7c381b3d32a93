"""What RL in a latent action space needs beside the wrappers (used by ``examples/*_latent.py``).

- :mod:`~latent_gym.rl.config`: :class:`LatentRLArgs`, the arguments every latent-space RL
  script shares, :func:`latent_space_dirs` (the given LAM and decoder, or the tiny pipeline's,
  built through :func:`latent_gym.pipeline.run_pipeline`) and :func:`latent_env_kwargs`;
- :mod:`~latent_gym.rl.callbacks`: :class:`SuccessRateCallback` for stable-baselines3;
- :mod:`~latent_gym.rl.evaluation`: :func:`evaluate_success_rate` and :func:`finish_training`;
- :mod:`~latent_gym.rl.plotting`: :func:`save_training_report` (curve PNG + results.json);
- :mod:`~latent_gym.rl.ppo`: :class:`PPOConfig` and :func:`train_ppo`, PPO from state observations in
  the ``physical``, ``latent`` or ``latent-bc`` space (``examples/ppo_latent.py``,
  ``benchmarks/rl_latent_vs_physical.py``), optionally in a PCA box fitted to the demonstrations'
  latents (``latent_box="pca"``, :func:`fit_basis`) and with actions held for ``hold_steps``;
- :mod:`~latent_gym.rl.vec_env`: :class:`LatentActionVecEnv`, batched decoding for SB3 vector envs;
- :mod:`~latent_gym.rl.throughput`: :func:`training_env_throughput`, the training env's steps/s without learning;
- :mod:`~latent_gym.rl.bc`: :class:`BCConfig`, the behaviour-cloned latent policy PPO starts from;
- :mod:`~latent_gym.rl.policies`: :class:`DecodedActorPolicy`, the actor that trains the decoder online;
- :mod:`~latent_gym.rl.latent_analysis`: :func:`latent_spread`, :func:`step_effect` and the reach
  helpers, what a latent box offers an exploring agent (``benchmarks/latent_space_analysis.py``).
"""

from latent_gym.rl.bc import BCConfig, collect_latent_demos, pretrain_actor
from latent_gym.rl.callbacks import SuccessRateCallback
from latent_gym.rl.config import FLAGS, TINY_PIPELINE, LatentRLArgs, latent_env_kwargs, latent_space_dirs
from latent_gym.rl.evaluation import evaluate_success_rate, finish_training
from latent_gym.rl.latent_analysis import LatentSpread, StepEffect, latent_spread, step_effect
from latent_gym.rl.plotting import save_training_report
from latent_gym.rl.policies import DecodedActorPolicy
from latent_gym.rl.ppo import (
    SPACES,
    LearningCurve,
    NormalizedAgent,
    PPOConfig,
    check_space,
    fit_basis,
    make_ppo,
    make_training_env,
    train_ppo,
)
from latent_gym.rl.throughput import training_env_throughput
from latent_gym.rl.vec_env import LatentActionVecEnv

__all__ = [
    "FLAGS",
    "SPACES",
    "TINY_PIPELINE",
    "BCConfig",
    "DecodedActorPolicy",
    "LatentActionVecEnv",
    "LatentRLArgs",
    "LatentSpread",
    "LearningCurve",
    "NormalizedAgent",
    "PPOConfig",
    "StepEffect",
    "SuccessRateCallback",
    "check_space",
    "collect_latent_demos",
    "evaluate_success_rate",
    "finish_training",
    "fit_basis",
    "latent_env_kwargs",
    "latent_space_dirs",
    "latent_spread",
    "make_ppo",
    "make_training_env",
    "pretrain_actor",
    "save_training_report",
    "step_effect",
    "train_ppo",
    "training_env_throughput",
]
