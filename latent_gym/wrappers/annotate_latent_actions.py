"""Attach the latent action an inverse dynamics model infers to every step's info.

``info["latent_action"] = IDM(o_t, o_t+1)``: the paper's Stage II annotator run inside an env
loop. :class:`AnnotateLatentActions` wraps a single env; its vector counterpart
:class:`latent_gym.wrappers.vector.AnnotateLatentActions` makes one batched IDM call per vector step.
"""

from __future__ import annotations

import gymnasium as gym

from latent_gym.scoring import score_transitions
from latent_gym.wrappers.transitions import (
    FrameSource,
    TransitionTracker,
    check_lam,
    reject_vector_env,
)


class AnnotateLatentActions(gym.Wrapper):
    """Add ``info["latent_action"]``, the LAM's latent action for the step just taken.

    Args:
        env: an env that gives pixels: ``obs[pixels_key]`` (one HxWx3 image, or a dict of
            cameras, see ``camera``), an observation that is itself an image, or
            ``render_mode="rgb_array"``.
        lam: a latent action model (:class:`latent_gym.lam.protocol.LatentActionModel`).
        pixels_key: observation key holding the frames.
        camera: with several cameras under ``pixels_key``, the one the LAM reads.

    Frames whose size differs from ``lam.image_size`` are resized with ``cv2.INTER_AREA``.
    ``info["latent_action"]`` is a float32 array of shape ``(lam.latent_dim,)``.
    A constant frame (every pixel equal) after frames that were not is warned about once
    (``ConstantFrameWarning``, naming the env): black frames are never data.
    For a ``gymnasium.vector.VectorEnv`` use :class:`latent_gym.wrappers.vector.AnnotateLatentActions`.
    """

    def __init__(self, env: gym.Env, lam, pixels_key: str = "pixels", camera: str | None = None):
        reject_vector_env(env, "AnnotateLatentActions")
        super().__init__(env)
        check_lam(lam, needs_fdm=False, wrapper=type(self).__name__)
        self.lam = lam
        self.frame_source = FrameSource(env, pixels_key, camera)
        self._tracker = TransitionTracker(self.frame_source, lam.image_size, wrapper=type(self).__name__)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._tracker.reset(obs)
        return obs, info

    def step(self, action):
        self._tracker.check_started()
        obs, reward, terminated, truncated, info = self.env.step(action)
        _, obs_frames, next_frames, _ = self._tracker.step(obs, terminated, truncated, info)
        transitions = score_transitions(self.lam, obs_frames, next_frames, predict=False)
        info = dict(info)
        info["latent_action"] = transitions.latents[0]
        return obs, reward, terminated, truncated, info
