"""Deterministic evaluation of a trained agent, and the end of an example's run."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from latent_gym.rl.callbacks import SuccessRateCallback
from latent_gym.rl.config import LatentRLArgs
from latent_gym.rl.plotting import save_training_report


def evaluate_success_rate(model, env, episodes: int, seed: int = 10_000) -> float:
    """Fraction of ``episodes`` the deterministic policy solves (``info["is_success"]``)."""
    successes = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                successes += bool(info.get("is_success", False))
                break
    return successes / episodes


def finish_training(model, callback: SuccessRateCallback, args: LatentRLArgs, env_id: str, env_kwargs: dict, name: str) -> float:
    """Save the agent, evaluate it, write the curve PNG and results.json; returns the success rate."""
    import gymnasium as gym

    out = Path(args.out)
    model.save(out / f"{name.lower()}_agent")
    env = gym.make(env_id, **env_kwargs)
    try:
        final = evaluate_success_rate(model, env, args.eval_episodes, seed=args.seed + 10_000)
    finally:
        env.close()
    png = save_training_report(callback.curve, final, out, f"{name} in the latent space of {args.env_id}",
                               {"args": dataclasses.asdict(args)})  # fmt: skip
    print(f"final success rate over {args.eval_episodes} episodes: {final:.2f}; curve: {png}")
    return final
