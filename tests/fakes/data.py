"""Moving-square datasets: recorded on disk (Minari, through the library) or in memory."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from fakes.envs import SQUARE_SIDE, FakePixelEnv, PatchEnv, paint_square

SQUARE_IMAGE_SIZE = 16
SQUARE_EPISODES = 6
SQUARE_STEPS = 10


def record_fake_episodes(path, seeds, strip_actions=False, **env_kwargs):
    """Record one :class:`FakePixelEnv` episode per seed with seeded random actions through
    ``RecordFramePairs`` (action-free with ``strip_actions``); returns ``path``."""
    from latent_gym.wrappers import RecordFramePairs

    env = RecordFramePairs(FakePixelEnv(**env_kwargs), path, strip_actions=strip_actions)
    for seed in seeds:
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            done = terminated or truncated
    env.close()
    return path


def write_square_recording(root, num_episodes=SQUARE_EPISODES, steps=SQUARE_STEPS, size=SQUARE_IMAGE_SIZE, seed=0):
    """Write episodes straight to disk (no env) where a white square moves by the integer 2-D
    action on a dark background; returns ``root``."""
    from latent_gym.data.minari_io import EpisodeInfo, write_episode

    rng = np.random.default_rng(seed)
    info = EpisodeInfo(env_id="Square-v0", task_id="Square-v0", camera="front", image_shape=(size, size, 3), action_dim=2)
    for episode in range(num_episodes):
        position = rng.integers(2, size - 6, 2)
        actions = rng.integers(-1, 2, (steps, 2)).astype(np.float32)
        frames = np.zeros((steps + 1, size, size, 3), np.uint8)
        frames[:] = rng.integers(0, 60, 3)
        for t in range(steps + 1):
            paint_square(frames[t], *position, 255)
            if t < steps:
                position = np.clip(position + actions[t].astype(int), 0, size - SQUARE_SIDE)
        write_episode(
            root,
            pixels=frames,
            actions=actions,
            rewards=np.zeros(steps),
            terminations=np.eye(1, steps, steps - 1, dtype=bool)[0],
            truncations=np.zeros(steps, bool),
            is_success=np.zeros(steps + 1, bool),
            seed=episode,
            info=info,
            action_space=gym.spaces.Box(-1, 1, (2,), np.float32),
        )
    return root


def patch_episodes(count: int, length: int = 12, seed: int = 0) -> list[dict]:
    """``count`` :class:`PatchEnv` episodes of random moves, as ``load_episodes`` returns them
    (``pixels`` and ``actions``)."""
    env = PatchEnv(episode_length=length)
    rng = np.random.default_rng(seed)
    episodes = []
    for index in range(count):
        obs, _ = env.reset(seed=seed + index)
        frames, actions = [obs["pixels"]], []
        for _ in range(length):
            action = rng.uniform(-0.5, 0.5, 2).astype(np.float32)
            obs, *_ = env.step(action)
            frames.append(obs["pixels"])
            actions.append(action)
        episodes.append({"pixels": np.stack(frames), "actions": np.stack(actions)})
    return episodes


def moving_square_pairs(count: int, image_size: int = SQUARE_IMAGE_SIZE, seed: int = 0, max_shift: int = 2):
    """(obs, next_obs, shift): uint8 (N, H, W, 3) frames where a square moves by shift (dx, dy)."""
    rng = np.random.default_rng(seed)
    obs = np.full((count, image_size, image_size, 3), 20, dtype=np.uint8)
    next_obs = obs.copy()
    shifts = rng.integers(-max_shift, max_shift + 1, size=(count, 2))
    for i, (dx, dy) in enumerate(shifts):
        x, y = rng.integers(max_shift, image_size - SQUARE_SIDE - max_shift, size=2)
        paint_square(obs[i], y, x, (230, 180, 40))
        paint_square(next_obs[i], y + dy, x + dx, (230, 180, 40))
    return obs, next_obs, shifts.astype(np.float32)


def to_tensor(frames: np.ndarray):
    """uint8 (N, H, W, 3) frames -> float torch tensor (N, 3, H, W) in [0, 1]."""
    import torch  # here, so that importing the fakes (a subprocess's env module) stays light

    return torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 255.0
