"""LatentActionSpace takes any object with the Decoder protocol, not only LatentActionDecoder."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from latent_gym.decoders import Decoder, DecoderConfig, LatentActionDecoder
from latent_gym.wrappers.latent_action_space import LatentActionSpace


class ActionRecorder(gym.Env):
    """A 2-D action env that keeps the actions it receives; observations are 8x8 frames."""

    observation_space = spaces.Box(0, 255, (8, 8, 3), np.uint8)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self):
        self.received = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.full((8, 8, 3), 7, np.uint8), {}

    def step(self, action):
        self.received.append(np.asarray(action))
        return np.full((8, 8, 3), 9, np.uint8), 0.0, False, False, {}


class HalvingHead:
    """Not a torch module nor a latent_gym class: physical action = first two latents / 2,
    plus the mean frame value / 1000 when it reads frames."""

    latent_dim, action_dim = 3, 2

    def __init__(self, condition_on_obs=False):
        self.condition_on_obs = condition_on_obs
        self.frames_seen = []

    def decode(self, unit_latents, frames=None):
        actions = np.asarray(unit_latents)[:, :2] / 2.0
        if self.condition_on_obs:
            self.frames_seen.append(frames)
            actions = actions + np.asarray(frames).mean(axis=(1, 2, 3))[:, None] / 1000.0
        return actions


def test_a_plain_object_with_the_protocol_drives_the_env():
    head = HalvingHead()
    assert isinstance(head, Decoder) and isinstance(LatentActionDecoder(DecoderConfig(3, 2)), Decoder)
    env = LatentActionSpace(ActionRecorder(), head)
    assert env.action_space == spaces.Box(-1.0, 1.0, (3,), np.float32)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, -1.0, 0.2], np.float32))
    np.testing.assert_allclose(env.unwrapped.received[-1], [0.25, -0.5])
    np.testing.assert_allclose(info["physical_action"], [0.25, -0.5])


def test_an_obs_conditioned_head_gets_the_current_frame():
    head = HalvingHead(condition_on_obs=True)
    env = LatentActionSpace(ActionRecorder(), head)
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    env.step(np.zeros(3, np.float32))
    assert [int(frames[0, 0, 0, 0]) for frames in head.frames_seen] == [7, 9]
    np.testing.assert_allclose(env.unwrapped.received[-1], [0.009, 0.009])


def test_an_object_without_the_protocol_is_refused_by_name():
    with pytest.raises(TypeError, match="Decoder.*latent_dim, action_dim, condition_on_obs, decode.*object"):
        LatentActionSpace(ActionRecorder(), object())
