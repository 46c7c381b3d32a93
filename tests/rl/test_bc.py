"""Behaviour cloning's regression (CloneRegression, pretrain_actor) on a bare SB3 actor-critic."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from latent_gym.rl.bc import BCConfig, CloneRegression, pretrain_actor


class Normalizer:
    """What CloneRegression reads of VecNormalize: its statistics and ``normalize_obs``."""

    obs_rms = None

    def normalize_obs(self, states):
        if self.obs_rms is None:
            return states
        return np.clip((states - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + 1e-8), -10, 10).astype(np.float32)


class Model:
    def __init__(self, policy):
        self.policy = policy


def actor_critic():
    from stable_baselines3.common.policies import ActorCriticPolicy

    torch.manual_seed(0)
    box = spaces.Box(-np.inf, np.inf, (5,), np.float32)
    return ActorCriticPolicy(box, spaces.Box(-1, 1, (3,), np.float32), lambda _: 3e-4, net_arch=[16])


def demonstrations():
    rng = np.random.default_rng(0)
    states = rng.normal(0, 2, (40, 5)).astype(np.float32)
    return states, np.tanh(states[:, :3] * 0.5).astype(np.float32)


# Recorded from the pre-refactor regression (commit 47b3109, its own loop) on this machine: the loss
# of every step of pretrain_actor, then of two regularization calls (the second at another rate).
BC_REFERENCE = {
    "steps": [0.35397037863731384, 0.34489020705223083, 0.4132809638977051, 0.31899094581604004, 0.40093448758125305,
              0.24014043807983398, 0.2872450053691864, 0.28383615612983704, 0.32761386036872864, 0.26501789689064026,
              0.3395903408527374],
    "pretrain_mse": 0.309623658657074,
    "mse": 0.2777021825313568,
}  # fmt: skip


def test_the_shared_loop_leaves_a_fixed_seed_regression_unchanged(monkeypatch):
    """pretrain_actor and CloneRegression.fit give the very losses of the pre-refactor regression
    (reference recorded from commit 47b3109 on this machine)."""
    from fakes.losses import record_losses

    states, targets = demonstrations()
    config = BCConfig(steps=6, batch_size=16, learning_rate=3e-3)
    model, normalizer = Model(actor_critic()), Normalizer()
    losses = record_losses(monkeypatch)
    pretrain_mse = pretrain_actor(model, normalizer, states, targets, config)
    regression = CloneRegression(model.policy, normalizer, states, targets, config)
    regression.fit(3)
    regression.fit(2, learning_rate=1e-4)
    observed = {"steps": losses, "pretrain_mse": pretrain_mse, "mse": regression.mse()}
    assert observed == BC_REFERENCE


def test_the_regression_moves_the_actor_towards_the_demonstrations():
    states, targets = demonstrations()
    config = BCConfig(steps=200, batch_size=16, learning_rate=3e-3)
    model, normalizer = Model(actor_critic()), Normalizer()
    before = CloneRegression(model.policy, normalizer, states, targets, config).mse()
    assert pretrain_actor(model, normalizer, states, targets, config) < 0.5 * before
    assert model.policy.log_std.detach().numpy() == pytest.approx(np.full(3, config.log_std))
