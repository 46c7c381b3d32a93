"""Helpers shared by the LAM wrappers: finding frames, resizing them, batched IDM/FDM calls,
and the bookkeeping of vector-env autoreset.

Single-env wrappers call these with a batch of one; vector wrappers with the sub-envs whose
step was a real transition, so every vector step makes one IDM call (and one FDM call when
scoring) whatever the number of sub-envs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from latent_gym.lam.model import LatentActionModelModule
from latent_gym.metrics import resize_frames
from latent_gym.metrics.gains import PairGains, gains_of_unit_tensors
from latent_gym.wrappers._constant_frames import ConstantFrameWatch


def _is_image_space(space: spaces.Space) -> bool:
    return isinstance(space, spaces.Box) and len(space.shape) == 3 and space.shape[-1] == 3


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
            if not _is_image_space(pixels):
                raise ValueError(f"obs[{self.pixels_key!r}] must be HxWx3 images, its space is {pixels}")
            return "observation"
        if _is_image_space(space):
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


def check_lam(lam, needs_fdm: bool, wrapper: str) -> None:
    """Fail early on an object that is not a LAM, or one without an FDM where one is needed."""
    missing = [name for name in ("encode", "latent_dim", "image_size") if not hasattr(lam, name)]
    if missing:
        raise TypeError(f"{wrapper} needs a latent action model (see latent_gym.lam.protocol); {type(lam).__name__} lacks {missing}")
    if needs_fdm and not getattr(lam, "can_predict", False):
        raise ValueError(
            f"{wrapper} needs a LAM with a forward dynamics model (can_predict=True) to score predicted frames; "
            f"this one cannot predict (e.g. a cfd_ae model). Use AnnotateLatentActions and "
            "latent_gym.metrics.fit_probe for its probe metrics instead"
        )


@dataclass
class TransitionBatch:
    """IDM/FDM results for a batch of transitions (o_t, o_t+1)."""

    latents: np.ndarray
    """(B, d_z) float32 latent actions z_t = IDM(o_t, o_t+1)."""
    gains: PairGains | None = None
    """(B,) float64 SSIM and MSE gains (NaN where o_t == o_t+1) and their denominators, the
    copy baseline's errors (None when not scored)."""


def _model_inputs(lam, frames: np.ndarray):
    """What the LAM is handed. latent_gym's own models get the uint8 (B, H, W, 3) frames as a
    tensor on their device (copied once, and uint8 needs no NaN check); any other LAM gets the
    protocol's numpy uint8 frames."""
    if not isinstance(lam, LatentActionModelModule):
        return frames
    return torch.from_numpy(np.ascontiguousarray(frames)).to(lam.device)


def _unit_float64(images, device: torch.device) -> torch.Tensor:
    """uint8 (B, H, W, 3) frames, or a prediction (numpy (B, H, W, 3), or torch (B, 3, H, W)
    from latent_gym's models) in [0, 1], as float64 (B, 3, H, W) on the [0, 1] scale on
    ``device``."""
    tensor = torch.as_tensor(images)
    is_uint8 = tensor.dtype == torch.uint8
    if is_uint8 or isinstance(images, np.ndarray):
        tensor = tensor.permute(0, 3, 1, 2)
    tensor = tensor.to(device=device, dtype=torch.float64)
    return (tensor / 255.0 if is_uint8 else tensor).contiguous()


def _checked_prediction(predicted, current: torch.Tensor, device: torch.device) -> torch.Tensor:
    """The FDM's output as float64 (B, 3, H, W), refused with a clear message where it is not
    a finite batch of frames like ``current`` (a NaN gain would pass for an identical frame)."""
    if torch.as_tensor(predicted).ndim != 4:
        raise ValueError(f"the LAM's predict() returned an array of shape {tuple(np.shape(predicted))}, expected a batch of frames")
    prediction = _unit_float64(predicted, device)
    if prediction.shape != current.shape:
        raise ValueError(f"the LAM's predict() returned frames of shape {tuple(prediction.shape)} (as B, C, H, W), "
                         f"expected {tuple(current.shape)}")
    if not torch.isfinite(prediction).all():
        raise ValueError("the LAM's predict() returned NaN or infinite pixels")
    return prediction


def infer_transitions(lam, obs_frames: np.ndarray, next_frames: np.ndarray, score: bool, latents: np.ndarray | None = None) -> TransitionBatch:
    """One IDM call (skipped when ``latents`` are given) and, when scoring, one FDM call.

    Frames are (B, H, W, 3) and are brought to the LAM's image size first. A torch LAM gets
    them on its device once; its prediction and the gains stay there, and only the latents and
    the (B,) gains come back.
    """
    size = int(lam.image_size)
    obs_input = _model_inputs(lam, resize_frames(obs_frames, size))
    next_input = _model_inputs(lam, resize_frames(next_frames, size))
    with torch.no_grad():
        latent_output = lam.encode(obs_input, next_input) if latents is None else latents
        latents = np.asarray(torch.as_tensor(latent_output).detach().cpu(), dtype=np.float32)
        expected = (len(obs_frames), int(lam.latent_dim))
        if latents.shape != expected:
            raise ValueError(f"the LAM's encode() returned latents of shape {latents.shape}, expected {expected}")
        if not np.isfinite(latents).all():
            raise ValueError("the LAM's encode() returned NaN or infinite latent actions")
        if not score:
            return TransitionBatch(latents=latents)
        on_device = isinstance(obs_input, torch.Tensor)
        device = obs_input.device if on_device else torch.device("cpu")
        # The FDM reads the checked latents (on the model's device for latent_gym's models).
        predicted = lam.predict(obs_input, torch.from_numpy(latents).to(device) if on_device else latents)
        current, target = _unit_float64(obs_input, device), _unit_float64(next_input, device)
        gains = gains_of_unit_tensors(current, target, _checked_prediction(predicted, current, device))
    return TransitionBatch(latents=latents, gains=PairGains(*(values.cpu().numpy() for values in gains)))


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

    def __init__(self, source: FrameSource, image_size: int, num_envs: int = 1, mode: AutoresetMode | None = None,
                 wrapper: str = "a latent_gym wrapper"):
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
