"""PPO (stable-baselines3) acting in the latent action space of a Franka task.

The agent picks latent actions in [-1, 1]^d_z; LatentActionSpace decodes them into the task's
7-DoF end-effector actions with a latent-to-action decoder fitted on a LAM's IDM latents. Without
--lam/--decoder, a tiny LAM and decoder are built first from a few expert episodes.

    python examples/ppo_latent.py --total-timesteps 20000 --obs-type state
    python examples/ppo_latent.py --obs-type pixels --image-size 64 --lam runs/lam --decoder runs/decoder
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import latent_gym  # noqa: F401  (registers latent_gym/ and latent_gym/Latent- ids)
from latent_gym.cli import parse_script_args
from latent_gym.rl import FLAGS, LatentRLArgs, SuccessRateCallback, finish_training, latent_env_kwargs


@dataclass
class Args(LatentRLArgs):
    """PPO in a LAM's latent action space (shared flags: latent_gym.rl.LatentRLArgs)."""

    out: str = "runs/ppo_latent"
    """Output folder: training_curve.png, results.json, ppo_agent.zip and the tiny pipeline."""
    num_envs: int = 2
    """Parallel envs (DummyVecEnv); PPO collects n_steps from each per update."""
    n_steps: int = 256
    """PPO rollout length per env."""
    batch_size: int = 64
    """PPO minibatch size."""
    learning_rate: float = 3e-4
    """Adam learning rate."""


def main(args: Args) -> float:
    torch.set_num_threads(args.threads)
    # 1. The latent-action env: gym.make("latent_gym/Latent-<Task>", lam=..., decoder=...).
    env_id, env_kwargs = latent_env_kwargs(args)
    envs = make_vec_env(env_id, n_envs=args.num_envs, seed=args.seed, env_kwargs=env_kwargs)
    # 2. An ordinary SB3 agent; its Box(-1, 1, (d_z,)) action space is the latent one.
    model = PPO(args.policy, envs, n_steps=args.n_steps, batch_size=args.batch_size,
                learning_rate=args.learning_rate, seed=args.seed, device="cpu", verbose=1)  # fmt: skip
    model.set_logger(configure(args.out, ["stdout", "csv"]))  # progress.csv beside the curve
    success = SuccessRateCallback()
    model.learn(total_timesteps=args.total_timesteps, callback=success)
    envs.close()
    # 3. Deterministic evaluation, training curve PNG and results.json.
    return finish_training(model, success, args, env_id, env_kwargs, "PPO")


if __name__ == "__main__":
    main(parse_script_args(Args, flags=FLAGS))
