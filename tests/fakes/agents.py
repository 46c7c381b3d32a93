"""Agents for the evaluation tests, with stable-baselines3's ``predict`` over a vector env's batch.

``ExpertActionInObs`` wraps one sub-env so its observation carries the action of the task's
scripted expert (``latent_gym.envs.make_expert``, which reads the simulator of its own env):
``ExpertAgent`` then acts from observations alone, in sync and in spawned async workers alike
(this module is imported by name there, so it must stay importable from ``tests/``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import Wrapper, spaces

EXPERT_KEY = "expert_action"
PRESS = "latent_gym/FrankaPressButton-v0"
"""A task the fast expert solves in 6-7 steps."""
TINY = {"obs_type": "pixels", "image_size": 16, "max_episode_steps": 12}
"""Env kwargs of the evaluation tests: tiny frames, and random episodes cut at 12 steps."""


class ExpertActionInObs(Wrapper):
    """Adds ``obs["expert_action"]``: what a fresh ``make_expert(env, style=style)`` does next."""

    def __init__(self, env, style: str = "fast"):
        super().__init__(env)
        self.style = style
        self.observation_space = spaces.Dict({**env.observation_space.spaces, EXPERT_KEY: env.action_space})
        self.expert = None

    def _with_expert(self, obs):
        return {**obs, EXPERT_KEY: np.asarray(self.expert(obs), dtype=np.float32)}

    def reset(self, *, seed=None, options=None):
        from latent_gym.envs import make_expert

        obs, info = self.env.reset(seed=seed, options=options)
        self.expert = make_expert(self.env, style=self.style)
        self.expert.reset()
        return self._with_expert(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._with_expert(obs), reward, terminated, truncated, info


class ExpertAgent:
    """Plays ``obs["expert_action"]``; records every ``set_instructions`` and ``episode_start`` it gets."""

    def __init__(self):
        self.instructions: list[list[str]] = []
        self.episode_starts: list[np.ndarray] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def set_instructions(self, instructions: list[str]) -> None:
        self.instructions.append(list(instructions))

    def env_kwargs(self) -> dict:
        return {"obs_type": "pixels", "image_size": 16}

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.episode_starts.append(np.array(episode_start, copy=True))
        return np.asarray(obs[EXPERT_KEY]), state


class RandomAgent:
    """Uniform actions in [-1, 1]^action_dim from a fixed seed (no optional methods)."""

    def __init__(self, action_dim: int = 7, seed: int = 0):
        self.action_dim, self.rng = action_dim, np.random.default_rng(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        batch = len(episode_start)
        return self.rng.uniform(-1, 1, (batch, self.action_dim)).astype(np.float32), state


class PixelMeanAgent:
    """Acts from each sub-env's own frame alone (its mean colour), so an episode's result depends only on its seed.

    An evaluation split into shards then gives each episode exactly the result the unsharded run
    gives it; ``devices`` records the ``device`` it was loaded on, as ``load_policy`` is called.
    """

    def __init__(self, action_dim: int = 2, device: str = "cpu"):
        self.action_dim, self.device = action_dim, device

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        pixels = obs["pixels"]["pixels"] if isinstance(obs["pixels"], dict) else obs["pixels"]
        colour = np.asarray(pixels, dtype=np.float64).mean(axis=(1, 2))  # (batch, 3)
        action = np.tile(colour / 127.5 - 1.0, (1, -(-self.action_dim // 3)))[:, : self.action_dim]
        return action.astype(np.float32), state
