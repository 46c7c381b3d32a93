"""HoldAction: an action held for k env steps, rewards summed, an episode end reported at once."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from fakes import PatchEnv
from latent_gym.wrappers import HoldAction, LatentActionSpace


class CountingEnv(gym.Env):
    """Reward t at step t, solved only at step ``solved_at``, terminated after ``length`` steps; keeps its actions."""

    observation_space = spaces.Box(-np.inf, np.inf, (1,), np.float64)
    action_space = spaces.Box(-1, 1, (2,), np.float32)

    def __init__(self, length: int = 7, solved_at: int = 2):
        self.length, self.solved_at = length, solved_at

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.actions = 0, []
        return np.array([0.0]), {}

    def step(self, action):
        self.t += 1
        self.actions.append(np.array(action))
        return np.array([float(self.t)]), float(self.t), self.t >= self.length, False, {"is_success": self.t == self.solved_at}


def test_hold_of_one_is_the_env_step_for_step():
    held, plain = HoldAction(CountingEnv(), 1), CountingEnv()
    assert held.reset(seed=0)[0] == plain.reset(seed=0)[0]
    for t in range(7):
        action = np.full(2, t / 10, np.float32)
        *ours, info = held.step(action)
        *theirs, plain_info = plain.step(action)
        assert ours == theirs and info == {**plain_info, "held_steps": 1}


def test_a_held_action_is_sent_k_times_and_the_rewards_summed():
    env = HoldAction(CountingEnv(length=20), 3)
    env.reset(seed=0)
    action = np.array([0.5, -0.25], np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    assert obs[0] == 3.0 and reward == 1 + 2 + 3 and not (terminated or truncated) and info["held_steps"] == 3
    assert len(env.unwrapped.actions) == 3 and all(np.array_equal(sent, action) for sent in env.unwrapped.actions)
    assert info["is_success"], "solved at the hold's second step: the hold counts as solved"
    _, reward, *_, info = env.step(action)
    assert reward == 4 + 5 + 6 and not info["is_success"]


def test_an_episode_end_inside_a_hold_is_reported_at_once():
    env = HoldAction(CountingEnv(length=5), 3)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    obs, reward, terminated, _, info = env.step(np.zeros(2, np.float32))
    assert terminated and obs[0] == 5.0 and reward == 4 + 5 and info["held_steps"] == 2
    assert len(env.unwrapped.actions) == 5  # nothing stepped after the end


def test_truncation_by_a_time_limit_ends_the_hold_too():
    env = HoldAction(gym.wrappers.TimeLimit(CountingEnv(length=100), max_episode_steps=4), 3)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    _, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert truncated and not terminated and info["held_steps"] == 1 and reward == 4


def test_a_held_latent_is_decoded_again_from_every_frame():
    from test_latent_action_space import make_decoder, spied_patch_env

    decoder = make_decoder(condition_on_obs=True)
    latent = np.array([0.9, -0.9, 0.5, 0.0], np.float32)
    held = HoldAction(LatentActionSpace(spied_patch_env(episode_length=20), decoder), 3)
    single = LatentActionSpace(spied_patch_env(episode_length=20), decoder)
    held.reset(seed=0)
    single.reset(seed=0)
    for _ in range(3):  # the same latent, one env step at a time, decoded from each new frame
        obs, _, _, _, info = single.step(latent)
    held_obs, _, _, _, held_info = held.step(latent)
    np.testing.assert_array_equal(held_obs["pixels"], obs["pixels"])
    np.testing.assert_allclose(held_info["physical_action"], info["physical_action"], atol=1e-6)


def test_holding_works_in_gymnasium_vector_envs_and_refuses_a_vector_env():
    envs = gym.vector.SyncVectorEnv([lambda: HoldAction(CountingEnv(length=5), 2) for _ in range(2)])
    envs.reset(seed=0)
    _, rewards, *_, infos = envs.step(np.zeros((2, 2), np.float32))
    np.testing.assert_array_equal(rewards, [3.0, 3.0])
    np.testing.assert_array_equal(infos["held_steps"], [2, 2])
    with pytest.raises(TypeError, match="wrap each sub-env"):
        HoldAction(envs, 2)
    with pytest.raises(ValueError, match="hold_steps must be an int >= 1, got 0"):
        HoldAction(PatchEnv(), 0)
    envs.close()
