"""Vector :class:`LatentActionSpace`: the latent actions of all sub-envs decoded in one batch."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from latent_gym.decoders.basis import LatentBasis
from latent_gym.decoders.protocol import Decoder
from latent_gym.wrappers.latent_action_space import _Decoding


class LatentActionSpace(VectorWrapper):
    """:class:`latent_gym.wrappers.LatentActionSpace` for vector envs, decoding all sub-envs' actions in one batch.

    Same arguments as the single-env wrapper. ``single_action_space`` is
    ``Box(-1, 1, (d_z,))`` (with a ``basis``, ``(k,)``) and ``action_space`` its batch of ``num_envs``. Under
    ``AutoresetMode.NEXT_STEP`` the action of a sub-env that is resetting is decoded as well
    and ignored by the vector env, as any physical action would be.
    """

    def __init__(
        self,
        env: gym.vector.VectorEnv,
        decoder: Decoder | str | Path,
        pixels_key: str = "pixels",
        camera: str | None = None,
        basis: LatentBasis | str | Path | None = None,
    ):
        super().__init__(env)
        self._decoding = _Decoding(env, decoder, env.single_action_space, pixels_key, camera, vector=True, basis=basis)
        self.decoder, self.basis = self._decoding.decoder, self._decoding.basis
        self.physical_action_space = env.single_action_space
        self.single_action_space = self._decoding.latent_action_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._decoding.last_obs = obs
        return obs, info

    def physical_actions(self, latent_actions) -> np.ndarray:
        """Physical actions (num_envs, d_a) for latent actions (num_envs, d_z or k), batched."""
        batch, single = self._decoding.check(latent_actions, "latent actions")
        if single or batch.shape[0] != self.num_envs:
            raise ValueError(
                f"latent actions must have shape ({self.num_envs}, {self._decoding.action_dim}), got shape {np.shape(latent_actions)}"
            )
        return self._decoding.physical(batch)

    def step(self, actions):
        physical = self.physical_actions(actions)
        obs, rewards, terminations, truncations, infos = self.env.step(physical)
        self._decoding.last_obs = obs
        infos = {**infos, "physical_action": physical, "_physical_action": np.ones(self.num_envs, dtype=bool)}
        return obs, rewards, terminations, truncations, infos
