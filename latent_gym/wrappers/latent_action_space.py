"""Act in a latent action space: a decoder turns latent actions into the env's physical ones.

The agent picks a latent action u in the unit box [-1, 1]^d_z (in the paper's LAP strategy,
the policy's latent head plays the agent; here any agent may), the wrapper maps it onto the latent range the
decoder saw in training, decodes it (optionally with the current frame o_t) into a physical
action, clips that to the env's action bounds and steps the env.

:class:`LatentActionSpace` wraps one env; :class:`latent_gym.wrappers.vector.LatentActionSpace`
wraps a vector env and decodes the actions of all sub-envs in one batch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from latent_gym.decoders.checkpoint import load_decoder
from latent_gym.decoders.modeling import check_latent_batch
from latent_gym.decoders.protocol import Decoder
from latent_gym.wrappers.transitions import FrameSource, reject_vector_env


def _as_decoder(decoder: Decoder | str | Path) -> Decoder:
    if isinstance(decoder, (str, Path)):
        return load_decoder(decoder)
    if not isinstance(decoder, Decoder):
        raise TypeError(
            f"decoder must be a checkpoint directory or implement latent_gym.decoders.Decoder "
            f"(latent_dim, action_dim, condition_on_obs, decode), got {type(decoder).__name__}"
        )
    if callable(getattr(decoder, "eval", None)):
        decoder.eval()  # torch heads: inference mode
    return decoder


class _Decoding:
    """What both wrappers share: the decoder, the physical bounds, and o_t when it is read."""

    def __init__(self, env, decoder, physical_space: spaces.Space, pixels_key: str, camera: str | None, vector: bool):
        self.decoder = _as_decoder(decoder)
        if not isinstance(physical_space, spaces.Box) or len(physical_space.shape) != 1:
            raise ValueError(f"LatentActionSpace needs an env with a 1-D Box action space, got {physical_space}")
        if physical_space.shape[0] != self.decoder.action_dim:
            raise ValueError(
                f"the decoder outputs {self.decoder.action_dim}-dim actions but the env's action space has shape "
                f"{physical_space.shape}: fit the decoder on data of this env"
            )
        self.physical_space = physical_space
        # Only o_t-conditioned decoders need frames; resolving the source now fails early.
        self.frame_source = FrameSource(env, pixels_key, camera, vector=vector) if self.decoder.condition_on_obs else None
        self.vector = vector
        self.last_obs: Any = None

    def physical(self, latent_batch: np.ndarray) -> np.ndarray:
        """Decoded, bound-clipped physical actions for unit-box latents (B, d_z)."""
        frames = None
        if self.frame_source is not None:
            if self.last_obs is None:
                raise gym.error.ResetNeeded("call reset() before step(): the decoder reads o_t")
            frames = self.frame_source.frames(self.last_obs)
            if not self.vector:
                frames = frames[None]  # the Decoder protocol decodes batches: one frame per latent
        actions = self.decoder.decode(latent_batch, frames)
        space = self.physical_space
        return np.clip(actions, space.low, space.high).astype(space.dtype)


class LatentActionSpace(gym.Wrapper):
    """Replace an env's physical action space with a decoder's latent one.

    Args:
        env: an env with a 1-D ``Box`` action space of the decoder's ``action_dim``.
        decoder: any :class:`~latent_gym.decoders.Decoder` (a fitted
            :class:`~latent_gym.decoders.LatentActionDecoder`, a policy's action head) or the
            directory of a saved decoder.
        pixels_key: observation key of the frames an o_t-conditioned decoder reads; an
            observation that is itself an image, or ``render_mode="rgb_array"``, also work
            (the same frame sources as :class:`~latent_gym.wrappers.AnnotateLatentActions`).
        camera: with several cameras in ``obs[pixels_key]``, the one the decoder reads.

    ``action_space`` is ``Box(-1, 1, (d_z,), float32)``; latent actions outside it are clipped,
    wrong shapes or NaN raise ValueError. ``info["physical_action"]`` holds the decoded action.
    For a ``gymnasium.vector.VectorEnv`` use :class:`latent_gym.wrappers.vector.LatentActionSpace`.
    """

    def __init__(self, env: gym.Env, decoder: Decoder | str | Path, pixels_key: str = "pixels", camera: str | None = None):
        reject_vector_env(env, "LatentActionSpace")
        super().__init__(env)
        self._decoding = _Decoding(env, decoder, env.action_space, pixels_key, camera, vector=False)
        self.decoder = self._decoding.decoder
        self.physical_action_space = env.action_space
        self.action_space = spaces.Box(-1.0, 1.0, (self.decoder.latent_dim,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._decoding.last_obs = obs
        return obs, info

    def physical_action(self, latent_action) -> np.ndarray:
        """The physical action the wrapper would send for ``latent_action`` in the current state."""
        if np.ndim(latent_action) != 1:
            raise ValueError(f"latent action must have shape ({self.decoder.latent_dim},), got shape {np.shape(latent_action)}")
        batch, _ = check_latent_batch(latent_action, self.decoder.latent_dim, "latent action")
        return self._decoding.physical(batch)[0]

    def step(self, action):
        physical = self.physical_action(action)
        obs, reward, terminated, truncated, info = self.env.step(physical)
        self._decoding.last_obs = obs
        return obs, reward, terminated, truncated, {**info, "physical_action": physical}
