"""Vector :class:`AnnotateLatentActions`: ``info["latent_action"]`` for all sub-envs, one IDM call per step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from latent_gym.scoring import score_transitions
from latent_gym.wrappers.transitions import (
    FrameSource,
    TransitionTracker,
    autoreset_mode,
    check_lam,
    masked_array,
    reset_mask,
)


class AnnotateLatentActions(VectorWrapper):
    """:class:`latent_gym.wrappers.AnnotateLatentActions` for vector envs: one batched IDM call per vector step.

    ``info["latent_action"]`` is ``(num_envs, latent_dim)`` with ``info["_latent_action"]``
    marking the sub-envs that made a real transition; under ``AutoresetMode.NEXT_STEP`` the
    reset step after a done is skipped (masked False, zeros), as its action was ignored.
    """

    def __init__(self, env: gym.vector.VectorEnv, lam, pixels_key: str = "pixels", camera: str | None = None):
        super().__init__(env)
        check_lam(lam, needs_fdm=False, wrapper="vector.AnnotateLatentActions")
        self.lam = lam
        self.frame_source = FrameSource(env, pixels_key, camera, vector=True)
        self._tracker = TransitionTracker(
            self.frame_source, lam.image_size, self.num_envs, autoreset_mode(env), wrapper="vector.AnnotateLatentActions"
        )

    def reset(self, *, seed=None, options: dict | None = None):
        mask = reset_mask(options, self.num_envs)
        obs, info = self.env.reset(seed=seed, options=options)
        self._tracker.reset(obs, mask)
        return obs, info

    def step(self, actions):
        self._tracker.check_started()
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        valid, obs_frames, next_frames, _ = self._tracker.step(obs, terminations, truncations, infos)
        infos = dict(infos)
        latents = np.zeros((0, int(self.lam.latent_dim)), dtype=np.float32)
        if valid.any():
            latents = score_transitions(self.lam, obs_frames, next_frames, predict=False).latents
        infos["latent_action"] = masked_array(latents, valid, (int(self.lam.latent_dim),), np.float32)
        infos["_latent_action"] = valid
        return obs, rewards, terminations, truncations, infos
