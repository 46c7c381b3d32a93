"""A tiny fake LAM and a tiny pixel env for the LAM wrapper tests (no torch model, no MuJoCo).

A module of its own (not conftest) so test files can import the classes by name.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class FakeLAM:
    """Deterministic stand-in for a LatentActionModel, counting its calls.

    IDM: z = the per-channel frame change weighted by a left-to-right ramp (3 values) and by a
    top-to-bottom ramp (3 values), so moving a patch right or down gives positive latents.
    FDM: o_t plus 0.8 times the change those latents imply, so gains vary step by step.
    Pure numpy: batched and one-by-one calls give bit-identical results.
    """

    latent_dim = 6

    def __init__(self, image_size: int = 16, can_predict: bool = True):
        self.image_size = image_size
        self.can_predict = can_predict
        self.encode_batches: list[int] = []
        self.predict_batches: list[int] = []
        ramp = np.linspace(-1.0, 1.0, image_size, dtype=np.float32)
        self.column_ramp = ramp[None, None, :, None]
        self.row_ramp = ramp[None, :, None, None]

    def _check(self, frames):
        assert frames.dtype == np.uint8 and frames.shape[1:] == (self.image_size, self.image_size, 3), frames.shape

    def encode(self, obs, next_obs):
        self._check(obs)
        self._check(next_obs)
        self.encode_batches.append(len(obs))
        change = (next_obs.astype(np.float32) - obs.astype(np.float32)) / 255.0
        by_column = (change * self.column_ramp).mean(axis=(1, 2))
        by_row = (change * self.row_ramp).mean(axis=(1, 2))
        return np.concatenate([by_column, by_row], axis=1).astype(np.float32)

    def predict(self, obs, z):
        self._check(obs)
        self.predict_batches.append(len(obs))
        implied = z[:, None, None, :3] * self.column_ramp + z[:, None, None, 3:] * self.row_ramp
        return np.clip(obs.astype(np.float32) / 255.0 + 0.8 * 3 * implied, 0.0, 1.0).astype(np.float32)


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
        frame[row : row + 4, col : col + 4] = (250, 200, 30)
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
    import gymnasium as gym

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


BLACKOUT_ENV_ID = "BlackoutPatch-v0"


class BlackoutPatchEnv(PatchEnv):
    """A PatchEnv whose frames (observations and ``render()``) turn all black from step
    ``black_after`` on, as a renderer that lost its GL context does: no error, just zeros."""

    def __init__(self, black_after: int = 2, **kwargs):
        super().__init__(**kwargs)
        self.black_after = black_after

    def _frame(self, flip: bool = False) -> np.ndarray:
        frame = super()._frame(flip)
        return np.zeros_like(frame) if self.steps >= self.black_after else frame


if BLACKOUT_ENV_ID not in gym.registry:
    gym.register(BLACKOUT_ENV_ID, entry_point=BlackoutPatchEnv)
