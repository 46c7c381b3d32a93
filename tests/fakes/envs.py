"""Tiny deterministic pixel envs (no MuJoCo) in which a square moves by the 2-D action.

``PatchEnv``: a 20x20 grey image and a 4x4 patch, fixed-length episodes (the wrapper tests).
``BlackoutPatchEnv``: a ``PatchEnv`` whose frames turn black (registered as ``BlackoutPatch-v0``).
``FakePixelEnv``: a seed-coloured background, seeded random episode lengths with ``is_success``,
cameras and an expert (the recording and dataset tests; registered as ``FakePixels-v0`` and the
slowed ``FakePixelsSlow-v0``). Importing this module registers the ids, so a subprocess can
``gym.make("fakes.envs:FakePixels-v0")`` given :func:`child_env`'s ``PYTHONPATH``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

TESTS_DIR = Path(__file__).resolve().parents[1]
ENV_ID = "FakePixels-v0"
SLOW_ENV_ID = "FakePixelsSlow-v0"
BLACKOUT_ENV_ID = "BlackoutPatch-v0"
SQUARE_SIDE = 4


def paint_square(frame: np.ndarray, top: int, left: int, colour, side: int = SQUARE_SIDE) -> np.ndarray:
    """Paint a ``side`` x ``side`` square of ``colour`` into the HxWx3 ``frame`` at (top, left), in place."""
    frame[top : top + side, left : left + side] = colour
    return frame


def child_env(**extra: str) -> dict:
    """``os.environ`` for a subprocess that imports the fakes by module name (``tests/`` on its PYTHONPATH)."""
    path = os.pathsep.join(p for p in (str(TESTS_DIR), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, **extra}


class PatchEnv(gym.Env):
    """A 20x20 grey image with a bright 4x4 patch that the 2-D action moves.

    A zero action leaves the frame unchanged (an identical-frame step). Episodes end after
    ``episode_length`` steps (terminated) so vector envs autoreset at known steps.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, episode_length: int = 4, obs_mode: str = "pixels", render_mode: str | None = None, size: int = 20):
        self.episode_length, self.obs_mode, self.render_mode, self.size = episode_length, obs_mode, render_mode, size
        image = spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.observation_space = {
            "pixels": spaces.Dict({"pixels": image}),
            "cameras": spaces.Dict({"pixels": spaces.Dict({"front": image, "side": image})}),
            "image": image,
            "state": spaces.Box(-np.inf, np.inf, (2,), np.float64),
        }[obs_mode]
        self.action_space = spaces.Box(-1, 1, (2,), np.float32)

    def _frame(self, flip: bool = False) -> np.ndarray:
        frame = np.full((self.size, self.size, 3), 60, np.uint8)
        row, col = np.clip(self.position.astype(int), 0, self.size - 4)
        paint_square(frame, row, col, (250, 200, 30))
        return frame[:, ::-1].copy() if flip else frame

    def _obs(self):
        if self.obs_mode == "pixels":
            return {"pixels": self._frame()}
        if self.obs_mode == "cameras":
            return {"pixels": {"front": self._frame(), "side": self._frame(flip=True)}}
        if self.obs_mode == "image":
            return self._frame()
        return self.position.copy()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = self.np_random.uniform(2, self.size - 6, size=2)
        self.steps = 0
        return self._obs(), {}

    def step(self, action):
        self.position = np.clip(self.position + 3 * np.asarray(action, dtype=np.float64), 0, self.size - 4)
        self.steps += 1
        return self._obs(), 0.0, self.steps >= self.episode_length, False, {}

    def render(self):
        return self._frame() if self.render_mode == "rgb_array" else None


def action_sequence(steps: int, num_envs: int, seed: int = 0) -> np.ndarray:
    """(steps, num_envs, 2) actions; every third step is zero (an identical-frame step)."""
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, num_envs, 2)).astype(np.float32)
    actions[::3] = 0.0
    return actions


def replay_as_sub_env(env, seed: int, actions: np.ndarray) -> list:
    """Step a single (wrapped) env the way one sub-env of a vector env under
    AutoresetMode.NEXT_STEP is stepped: per vector step, the step's info, or None for the
    reset step that follows each done (its action is ignored)."""
    env.reset(seed=seed)
    infos, needs_reset = [], False
    for action in actions:
        if needs_reset:
            env.reset()
            infos.append(None)
            needs_reset = False
            continue
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        needs_reset = terminated or truncated
    return infos


def run_vector(wrap, vector_class, num_envs: int, episode_length: int, steps: int):
    """Wrap a vector env of PatchEnvs with ``wrap``, step it ``steps`` times with
    :func:`action_sequence` actions; returns (wrapped env, actions, infos). Closes the env."""
    envs = vector_class([lambda: PatchEnv(episode_length) for _ in range(num_envs)])
    try:
        wrapped = wrap(envs)
        wrapped.reset(seed=list(range(num_envs)))
        actions = action_sequence(steps, num_envs)
        infos = [wrapped.step(step_actions)[-1] for step_actions in actions]
    finally:
        envs.close()
    assert isinstance(wrapped, gym.vector.VectorWrapper)
    return wrapped, actions, infos


class BlackoutPatchEnv(PatchEnv):
    """A PatchEnv whose frames (observations and ``render()``) turn all black from step
    ``black_after`` on, as a renderer that lost its GL context does: no error, just zeros."""

    def __init__(self, black_after: int = 2, **kwargs):
        super().__init__(**kwargs)
        self.black_after = black_after

    def _frame(self, flip: bool = False) -> np.ndarray:
        frame = super()._frame(flip)
        return np.zeros_like(frame) if self.steps >= self.black_after else frame


class FakePixelEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        image_size: int = 32,
        obs_type: str = "pixels",
        cameras=None,
        render_mode=None,
        min_length: int = 3,
        max_length: int = 8,
        step_seconds: float = 0.0,
    ):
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
            "pixels_agent_pos": spaces.Dict({"pixels": pixels, "agent_pos": state}),
        }[obs_type]
        self._position = np.zeros(2)

    def _draw(self, shift: int = 0) -> np.ndarray:
        size = self.image_size
        frame = np.empty((size, size, 3), np.uint8)
        frame[:] = self._background
        x, y = ((self._position + 1) / 2 * (size - 4)).astype(int)
        paint_square(frame, y, x, (255, 255 - 40 * shift, 0))
        return frame

    def _obs(self):
        if self.obs_type == "state":
            return self._position.copy()
        pixels = {name: self._draw(i) for i, name in enumerate(self.cameras)} if self.cameras else self._draw()
        obs = {"pixels": pixels}
        if self.obs_type in ("pixels_state", "pixels_agent_pos"):
            obs["state" if self.obs_type == "pixels_state" else "agent_pos"] = self._position.copy()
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


def register() -> None:
    """Register the fake ids (idempotent; done on import)."""
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point=FakePixelEnv, max_episode_steps=20)
    if SLOW_ENV_ID not in gym.registry:
        gym.register(SLOW_ENV_ID, entry_point=FakePixelEnv, max_episode_steps=20, kwargs={"step_seconds": 0.04})
    if BLACKOUT_ENV_ID not in gym.registry:
        gym.register(BLACKOUT_ENV_ID, entry_point=BlackoutPatchEnv)


register()
