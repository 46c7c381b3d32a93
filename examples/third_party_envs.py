"""latent_gym's wrappers on third-party suites: Meta-World MT1, FrankaKitchen-v1, gym-aloha and robosuite.

For each suite: (1) AnnotateLatentActions labels a short rollout with the LAM's latent actions;
(2) a decoder is fitted on those (z, a) pairs; (3) LatentActionSpace lets a random latent
policy act through that decoder while ScoreLatentActions scores the LAM's predictions.
The LAM is untrained unless --lam is given, so the numbers show the plumbing, not quality.

    python examples/third_party_envs.py --suites metaworld franka_kitchen gym_aloha --steps 30
    python examples/third_party_envs.py --suites robosuite   # robosuite Lift; robosuite is installed apart
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np
import torch

from latent_gym.cli import parse_script_args
from latent_gym.decoders import DecoderConfig, FitConfig, LatentActionPairs, fit_decoder
from latent_gym.third_party import SUITES, make_third_party_env, scripted_or_random_policy
from latent_gym.wrappers import AnnotateLatentActions, LatentActionSpace, ScoreLatentActions

# robosuite is not installed with latent_gym (see latent_gym.third_party.ROBOSUITE_INSTALL).
INSTALLED_SUITES = tuple(suite for suite in SUITES if suite != "robosuite")


def tiny_lam(image_size: int, lam_dir: str | None = None):
    """The LAM at ``lam_dir``, or an untrained small LAPO (d_z=8) at ``image_size``."""
    from latent_gym.lam import LAMConfig, build, load

    if lam_dir is not None:
        return load(lam_dir)
    torch.manual_seed(0)
    return build(LAMConfig(paradigm="lapo", regularizer="vae", latent_dim=8, image_size=image_size, width=8)).eval()


def run_suite(suite: str, image_size: int = 32, steps: int = 20, lam_dir: str | None = None, seed: int = 0) -> dict:
    lam = tiny_lam(image_size, lam_dir)

    # 1. Annotate a scripted (Meta-World) or random rollout with z_t = IDM(o_t, o_t+1).
    env = AnnotateLatentActions(make_third_party_env(suite, image_size=image_size), lam)
    policy = scripted_or_random_policy(env, seed)
    obs, _ = env.reset(seed=seed)
    latents, actions = [], []
    for _ in range(steps):
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        latents.append(info["latent_action"])
        actions.append(np.asarray(action, np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()

    # 2. A decoder z -> a fitted on those pairs (the last quarter of the steps held out).
    pairs = LatentActionPairs(np.stack(latents), np.stack(actions), np.arange(steps) * 4 // steps)
    train, val = pairs.subset(pairs.episode < 3), pairs.subset(pairs.episode == 3)
    config = DecoderConfig(lam.latent_dim, pairs.actions.shape[1], kind="mlp", hidden_sizes=(64, 64))
    decoder, report = fit_decoder(config, train, val, FitConfig(steps=100, batch_size=32, seed=seed), progress=False)

    # 3. Act in the latent space, scored: one short episode of random latent actions.
    env = LatentActionSpace(
        ScoreLatentActions(gym.wrappers.TimeLimit(make_third_party_env(suite, image_size=image_size), steps), lam), decoder
    )
    env.action_space.seed(seed)
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    env.close()
    return {
        "suite": suite,
        "latent_action_shape": list(np.shape(latents[0])),
        "latent_action_space": str(env.action_space),
        "physical_action_shape": list(info["physical_action"].shape),
        "decoder_val_mse": report["val"]["mse"],
        "lam_metrics": {key: info["lam_metrics"][key] for key in ("steps", "scored_steps", "ssim_gain", "mse_gain")},
    }


@dataclass(frozen=True)
class Args:
    """latent_gym's wrappers on third-party suites (each suite needs its package installed)."""

    suites: tuple[Literal[SUITES], ...] = INSTALLED_SUITES
    """Suites to run (robosuite only when asked: it is installed apart)."""
    image_size: int = 32
    """Square frame side."""
    steps: int = 20
    """Steps of each rollout."""
    lam: str | None = None
    """LAM checkpoint directory (default: an untrained tiny LAPO)."""


def main(args: Args) -> list[dict]:
    torch.set_num_threads(1)
    results = [run_suite(suite, args.image_size, args.steps, args.lam) for suite in args.suites]
    print(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main(parse_script_args(Args))
