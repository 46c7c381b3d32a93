"""Act in a latent action space: a decoder turns latent actions into the env's physical ones.

The agent picks a latent action u in the unit box [-1, 1]^d_z (in the paper's LAP strategy,
the policy's latent head plays the agent; here any agent may), the wrapper maps it onto the latent range the
decoder saw in training, decodes it (optionally with the current frame o_t) into a physical
action, clips that to the env's action bounds and steps the env. With a ``basis``
(:class:`~latent_gym.decoders.LatentBasis`) the agent acts in ``[-1, 1]^k`` over the principal
directions of the annotated latents instead, and the basis maps its action into the unit box first.

:class:`LatentActionSpace` wraps one env; :class:`latent_gym.wrappers.vector.LatentActionSpace`
wraps a vector env and decodes the actions of all sub-envs in one batch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from latent_gym.decoders.basis import LatentBasis, load_latent_basis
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


def _as_basis(basis: LatentBasis | str | Path | None, decoder: Decoder) -> LatentBasis | None:
    if isinstance(basis, (str, Path)):
        basis = load_latent_basis(basis)
    if basis is None:
        return None
    if not isinstance(basis, LatentBasis):
        raise TypeError(f"basis must be a LatentBasis or its checkpoint directory, got {type(basis).__name__}")
    if basis.latent_dim != decoder.latent_dim:
        raise ValueError(
            f"the basis maps into a {basis.latent_dim}-dim unit box but the decoder reads {decoder.latent_dim}-dim latents: "
            "fit the basis on this decoder's unit-box latents (decoder.unit_from_latent)"
        )
    return basis.eval()


class _Decoding:
    """What the latent wrappers share: the decoder (behind the basis, if any), the physical bounds, and o_t when it is read."""

    def __init__(self, env, decoder, physical_space: spaces.Space, pixels_key: str, camera: str | None, vector: bool, basis=None):
        self.decoder = _as_decoder(decoder)
        self.basis = _as_basis(basis, self.decoder)
        # What the agent acts in: the basis' k directions, or every latent dimension.
        self.action_dim = self.decoder.latent_dim if self.basis is None else self.basis.dimension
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

    @property
    def latent_action_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self.action_dim,), np.float32)

    def check(self, latent_actions, what: str = "latent action") -> tuple[np.ndarray, bool]:
        """``latent_actions`` as a float32 (B, action_dim) batch (see ``check_latent_batch``)."""
        return check_latent_batch(latent_actions, self.action_dim, what)

    def physical(self, latent_batch: np.ndarray) -> np.ndarray:
        """Decoded, bound-clipped physical actions for latent actions (B, action_dim): unit-box
        latents, or box actions that the basis maps into the unit box first."""
        frames = None
        if self.frame_source is not None:
            if self.last_obs is None:
                raise gym.error.ResetNeeded("call reset() before step(): the decoder reads o_t")
            frames = self.frame_source.frames(self.last_obs)
            if not self.vector:
                frames = frames[None]  # the Decoder protocol decodes batches: one frame per latent
        units = latent_batch if self.basis is None else self.basis.unit_from_action(latent_batch)
        actions = self.decoder.decode(units, frames)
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
        basis: a :class:`~latent_gym.decoders.LatentBasis` fitted to the decoder's annotated
            latents (or its directory): the agent then acts in its ``Box(-1, 1, (k,))`` over their
            top principal directions, scaled by their spread, instead of the decoder's unit box.

    ``action_space`` is ``Box(-1, 1, (d_z,), float32)`` (with a basis ``(k,)``); latent actions
    outside it are clipped, wrong shapes or NaN raise ValueError. ``info["physical_action"]`` holds
    the decoded action.
    For a ``gymnasium.vector.VectorEnv`` use :class:`latent_gym.wrappers.vector.LatentActionSpace`.
    """

    def __init__(
        self,
        env: gym.Env,
        decoder: Decoder | str | Path,
        pixels_key: str = "pixels",
        camera: str | None = None,
        basis: LatentBasis | str | Path | None = None,
    ):
        reject_vector_env(env, "LatentActionSpace")
        super().__init__(env)
        self._decoding = _Decoding(env, decoder, env.action_space, pixels_key, camera, vector=False, basis=basis)
        self.decoder, self.basis = self._decoding.decoder, self._decoding.basis
        self.physical_action_space = env.action_space
        self.action_space = self._decoding.latent_action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._decoding.last_obs = obs
        return obs, info

    def physical_action(self, latent_action) -> np.ndarray:
        """The physical action the wrapper would send for ``latent_action`` in the current state."""
        if np.ndim(latent_action) != 1:
            raise ValueError(f"latent action must have shape ({self._decoding.action_dim},), got shape {np.shape(latent_action)}")
        batch, _ = self._decoding.check(latent_action)
        return self._decoding.physical(batch)[0]

    def step(self, action):
        physical = self.physical_action(action)
        obs, reward, terminated, truncated, info = self.env.step(physical)
        self._decoding.last_obs = obs
        return obs, reward, terminated, truncated, {**info, "physical_action": physical}
