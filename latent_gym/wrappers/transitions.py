"""The core of the LAM wrappers: where frames come from, which steps are real transitions, and
the bookkeeping of vector-env autoreset (the IDM/FDM calls are :mod:`latent_gym.scoring`'s).

Single-env wrappers call these with a batch of one; vector wrappers with the sub-envs whose
step was a real transition, so every vector step makes one IDM call (and one FDM call when
scoring) whatever the number of sub-envs.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from latent_gym.frames import is_image_space, resize_frames
from latent_gym.wrappers._constant_frames import ConstantFrameWatch


class FrameSource:
    """Where a wrapper finds o_t: ``obs[pixels_key]`` (its ``camera`` entry for several cameras),
    an observation that is itself an HxWx3 image, or ``env.render()``.

    Decided once from the (single) observation space, so a missing source fails at wrapping
    time with a message that says how to make the env give pixels.
    """

    def __init__(self, env, pixels_key: str = "pixels", camera: str | None = None, vector: bool = False):
        self.env, self.pixels_key, self.camera = env, pixels_key, camera
        space = env.single_observation_space if vector else env.observation_space
        self.kind = self._resolve(space)

    def _resolve(self, space: spaces.Space) -> str:
        if isinstance(space, spaces.Dict) and self.pixels_key in space.spaces:
            pixels = space[self.pixels_key]
            if isinstance(pixels, spaces.Dict):
                cameras = list(pixels.spaces)
                if self.camera is None:
                    if len(cameras) > 1:
                        raise ValueError(f"the observation has several cameras {cameras}: pass camera=<one of them>")
                    self.camera = cameras[0]
                if self.camera not in cameras:
                    raise ValueError(f"camera {self.camera!r} is not among the observed cameras {cameras}")
                pixels = pixels[self.camera]
            if not is_image_space(pixels):
                raise ValueError(f"obs[{self.pixels_key!r}] must be HxWx3 uint8 images, its space is {pixels}")
            return "observation"
        if is_image_space(space):
            return "image_observation"
        if getattr(self.env, "render_mode", None) == "rgb_array":
            return "render"
        raise ValueError(
            f"the env gives no pixels: its observation space {space} has no {self.pixels_key!r} image key and "
            f"render_mode is {getattr(self.env, 'render_mode', None)!r}; make it with pixel observations "
            "(e.g. obs_type='pixels') or render_mode='rgb_array'"
        )

    def from_observation(self, obs: Any) -> np.ndarray:
        """Frame(s) of an observation (never ``render()``): (H, W, 3), or (N, H, W, 3) for vectors."""
        if self.kind == "image_observation":
            return np.asarray(obs)
        pixels = obs[self.pixels_key]
        if self.camera is not None:
            pixels = pixels[self.camera]
        return np.asarray(pixels)

    def frames(self, obs: Any) -> np.ndarray:
        """The current frame(s): (H, W, 3) for a single env, (N, H, W, 3) for a vector env."""
        if self.kind != "render":
            return self.from_observation(obs)
        rendered = self.env.render()
        if rendered is None:
            raise ValueError("env.render() returned None; make the env with render_mode='rgb_array'")
        return np.stack(rendered) if isinstance(rendered, (tuple, list)) else np.asarray(rendered)


def reject_vector_env(env, wrapper: str) -> None:
    """Single-env wrappers name their vector counterpart instead of misbehaving on a vector env."""
    if isinstance(env, gym.vector.VectorEnv):
        raise TypeError(f"{wrapper} wraps a single env; for a vector env use latent_gym.wrappers.vector.{wrapper}")


def check_lam(lam, needs_fdm: bool, wrapper: str) -> None:
    """Fail early on an object that is not a LAM, or one without an FDM where one is needed."""
    missing = [name for name in ("encode", "latent_dim", "image_size") if not hasattr(lam, name)]
    if missing:
        raise TypeError(
            f"{wrapper} needs a latent action model (see latent_gym.lam.protocol); {type(lam).__name__} lacks {missing}"
        )
    if needs_fdm and not getattr(lam, "can_predict", False):
        raise ValueError(
            f"{wrapper} needs a LAM with a forward dynamics model (can_predict=True) to score predicted frames; "
            f"this one cannot predict (e.g. a cfd_ae model). Use AnnotateLatentActions and "
            "latent_gym.metrics.fit_probe for its probe metrics instead"
        )


def autoreset_mode(env: gym.vector.VectorEnv) -> AutoresetMode:
    """The vector env's autoreset mode; NEXT_STEP (Gymnasium's default) when undeclared."""
    mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
    if not isinstance(mode, AutoresetMode):
        raise TypeError(f"env.metadata['autoreset_mode'] must be a gymnasium.vector.AutoresetMode, got {mode!r}")
    return mode


def reset_mask(options: dict | None, num_envs: int) -> np.ndarray:
    """Which sub-envs a vector ``reset(options=...)`` resets: ``options["reset_mask"]`` or all."""
    if options is None or "reset_mask" not in options:
        return np.ones(num_envs, dtype=bool)
    mask = np.asarray(options["reset_mask"], dtype=bool)
    if mask.shape != (num_envs,):
        raise ValueError(f"options['reset_mask'] must have shape ({num_envs},), got {mask.shape}")
    return mask


def final_frames(source: FrameSource, frames: np.ndarray, done: np.ndarray, infos: dict, image_size: int) -> np.ndarray:
    """Under AutoresetMode.SAME_STEP a done sub-env returns its reset frame; its real o_t+1 is
    in ``infos["final_obs"]``. Returns ``frames`` (already at ``image_size``) with those final
    frames, resized the same way, put back; only the done sub-envs are touched."""
    if not done.any():
        return frames
    if source.kind == "render":
        raise ValueError("under AutoresetMode.SAME_STEP the final frame is only in info['final_obs']: use pixel observations")
    frames = frames.copy()
    for index in np.flatnonzero(done):
        frames[index] = resize_frames(source.from_observation(infos["final_obs"][index])[None], image_size)[0]
    return frames


def masked_array(values: np.ndarray, mask: np.ndarray, shape_tail: tuple = (), dtype=np.float64) -> np.ndarray:
    """A (num_envs, *shape_tail) array holding ``values`` where ``mask`` is True and zeros
    elsewhere (Gymnasium's convention for vector infos, read together with ``info["_key"]``)."""
    out = np.zeros((len(mask), *shape_tail), dtype=dtype)
    out[mask] = values
    return out


class TransitionTracker:
    """Pairs each sub-env's new frame with its previous one, at the LAM's image size.

    ``step`` says which sub-envs made a real transition: under ``AutoresetMode.NEXT_STEP`` the
    step after a done is a reset whose action was ignored, so it is not one. A single env is
    tracked as one sub-env whose episodes end with an explicit ``reset()`` (``mode=None``).
    A constant frame after real ones is warned about once (:class:`ConstantFrameWatch`), in
    the name of ``wrapper``.
    """

    def __init__(
        self,
        source: FrameSource,
        image_size: int,
        num_envs: int = 1,
        mode: AutoresetMode | None = None,
        wrapper: str = "a latent_gym wrapper",
    ):
        self.source, self.image_size, self.num_envs, self.mode = source, int(image_size), num_envs, mode
        self.previous: np.ndarray | None = None
        self.pending_reset = np.zeros(num_envs, dtype=bool)
        self.constant_frames = ConstantFrameWatch(source.env, wrapper, num_envs)

    def _frames(self, obs: Any) -> np.ndarray:
        frames = self.source.frames(obs)
        frames = frames[None] if self.mode is None else frames
        self.constant_frames.check(frames)  # before resizing, which could flatten a near-constant frame
        return resize_frames(frames, self.image_size)

    def reset(self, obs: Any, mask: np.ndarray | None = None) -> None:
        """Record the first frames of the sub-envs in ``mask`` (all by default)."""
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        frames = self._frames(obs)
        if self.previous is None:
            self.previous = frames.copy()
        self.previous[mask] = frames[mask]
        self.pending_reset[mask] = False

    def check_started(self) -> None:
        """Raise ResetNeeded before the first reset (call it before stepping the env)."""
        if self.previous is None:
            raise gym.error.ResetNeeded("call reset() before step(): the wrapper needs the first frame o_0")

    def step(self, obs: Any, terminated, truncated, infos: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns (valid, obs_frames, next_frames, done): the frames of the valid sub-envs only.
        The wrappers call ``check_started`` before stepping the env."""
        frames = self._frames(obs)
        done = np.logical_or(np.atleast_1d(terminated), np.atleast_1d(truncated))
        next_frames = frames
        if self.mode is AutoresetMode.SAME_STEP:
            next_frames = final_frames(self.source, frames, done, infos, self.image_size)
        valid = ~self.pending_reset if self.mode is AutoresetMode.NEXT_STEP else np.ones(self.num_envs, dtype=bool)
        obs_frames = self.previous[valid]
        self.previous = frames
        if self.mode is AutoresetMode.NEXT_STEP:
            self.pending_reset = done & valid
        return valid, obs_frames, next_frames[valid], done & valid
