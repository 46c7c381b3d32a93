"""A tiny deterministic pixel env (no MuJoCo) for the recording and dataset tests.

A square moves by the action on a seed-coloured background; episodes end at a seeded random
length (terminated, with ``is_success`` True) or by the time limit. Importing this module
registers ``FakePixels-v0``, so a subprocess can use ``--env fake_pixel_env:FakePixels-v0``.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces

ENV_ID = "FakePixels-v0"
SLOW_ENV_ID = "FakePixelsSlow-v0"


class FakePixelEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, image_size: int = 32, obs_type: str = "pixels", cameras=None, render_mode=None,
                 min_length: int = 3, max_length: int = 8, step_seconds: float = 0.0):
        self.image_size = image_size
        self.obs_type = obs_type
        self.cameras = tuple(cameras) if cameras else ()
        self.render_mode = render_mode
        self.min_length, self.max_length = min_length, max_length
        self.step_seconds = step_seconds
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        image = spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        pixels = spaces.Dict({name: image for name in self.cameras}) if self.cameras else image
        state = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.observation_space = {
            "state": state,
            "pixels": spaces.Dict({"pixels": pixels}),
            "pixels_state": spaces.Dict({"pixels": pixels, "state": state}),
        }[obs_type]
        self._position = np.zeros(2)

    def _draw(self, shift: int = 0) -> np.ndarray:
        size = self.image_size
        frame = np.empty((size, size, 3), np.uint8)
        frame[:] = self._background
        x, y = ((self._position + 1) / 2 * (size - 4)).astype(int)
        frame[y : y + 4, x : x + 4] = (255, 255 - 40 * shift, 0)
        return frame

    def _obs(self):
        if self.obs_type == "state":
            return self._position.copy()
        pixels = {name: self._draw(i) for i, name in enumerate(self.cameras)} if self.cameras else self._draw()
        obs = {"pixels": pixels}
        if self.obs_type == "pixels_state":
            obs["state"] = self._position.copy()
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._position = self.np_random.uniform(-1, 1, 2)
        self._background = self.np_random.integers(0, 200, 3).astype(np.uint8)
        self._length = int(self.np_random.integers(self.min_length, self.max_length + 1))
        self._steps = 0
        return self._obs(), {"is_success": False}

    def step(self, action):
        if self.step_seconds:
            time.sleep(self.step_seconds)  # slow enough to be killed mid-run
        action = np.clip(np.asarray(action, np.float64), -1, 1)
        self._position = np.clip(self._position + 0.3 * action, -1, 1)
        self._steps += 1
        terminated = self._steps >= self._length
        return self._obs(), float(-np.abs(self._position).sum()), terminated, False, {"is_success": terminated}

    def render(self):
        return self._draw() if self.render_mode == "rgb_array" else None

    def make_expert(self, noise: float = 0.0, style: str = "human"):
        return FakeExpert(self, noise)  # one pace: both styles move the same way


class FakeExpert:
    """Moves the square toward the centre; noise drawn from the env's seeded generator."""

    def __init__(self, env: FakePixelEnv, noise: float):
        self.env, self.noise = env, noise

    def reset(self):
        pass

    def __call__(self, obs):
        action = -self.env._position + self.noise * self.env.np_random.standard_normal(2)
        return np.clip(action, -1, 1).astype(np.float32)


def record_fake_episodes(path, seeds, **env_kwargs):
    """Record one episode per seed with seeded random actions; returns ``path``."""
    from latent_gym.wrappers import RecordFramePairs

    env = RecordFramePairs(FakePixelEnv(**env_kwargs), path)
    for seed in seeds:
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            done = terminated or truncated
    env.close()
    return path


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point=FakePixelEnv, max_episode_steps=20)
    if SLOW_ENV_ID not in gym.registry:
        gym.register(SLOW_ENV_ID, entry_point=FakePixelEnv, max_episode_steps=20, kwargs={"step_seconds": 0.04})


register()
