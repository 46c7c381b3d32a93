"""Warn when an env that gave real frames starts giving constant ones (all pixels equal).

A renderer that lost its GL context returns all-black frames with no error; recorded or scored,
they pass for data. Black frames are never data, so the recording and scoring wrappers watch
for a constant frame after non-constant ones and warn once, naming the env.
"""

from __future__ import annotations

import warnings

import numpy as np


class ConstantFrameWarning(UserWarning):
    """An env gave a constant frame (every pixel equal) after frames that were not."""


def env_name(env) -> str:
    """The env's spec id and class (``"Meta-World/MT1 (SawyerPickPlaceEnvV3)"``), or its class;
    a vector env without a spec is named by its first sub-env where it holds them."""
    unwrapped = getattr(env, "unwrapped", env)
    spec = getattr(env, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return f"{spec.id} ({type(unwrapped).__name__})"
    sub_envs = getattr(unwrapped, "envs", None)
    if sub_envs:
        return f"{type(unwrapped).__name__} of {env_name(sub_envs[0])}"
    return type(unwrapped).__name__


def constant_frames(frames: np.ndarray) -> np.ndarray:
    """(N,) bool: True where a frame of (N, H, W, C) has every pixel equal to its first one."""
    frames = np.asarray(frames)
    flat = frames.reshape(len(frames), -1, frames.shape[-1])
    return (flat == flat[:, :1]).all(axis=(1, 2))


class ConstantFrameWatch:
    """Per (sub-)env, whether it has given a non-constant frame; warns once (per watch) when a
    constant frame follows one. ``wrapper`` and ``env`` name who saw it."""

    def __init__(self, env, wrapper: str, num_envs: int = 1):
        self.env, self.wrapper = env, wrapper
        self.seen_real = np.zeros(num_envs, dtype=bool)
        self.warned = False

    def check(self, frames: np.ndarray) -> None:
        """Look at the (num_envs, H, W, C) frames of one step or reset."""
        if self.warned:
            return
        constant = constant_frames(frames)
        after_real = constant & self.seen_real
        self.seen_real |= ~constant
        if after_real.any():
            self.warned = True
            index = int(np.flatnonzero(after_real)[0])
            where = f" (sub-env {index})" if len(self.seen_real) > 1 else ""
            pixel = tuple(int(value) for value in np.asarray(frames[index]).reshape(-1, frames.shape[-1])[0])
            warnings.warn(
                f"{self.wrapper}: env {env_name(self.env)}{where} gave a constant frame (every pixel {pixel}) after "
                "frames that were not constant; black or blank frames are never data. A renderer that lost its "
                "GL context does this silently (e.g. a Gymnasium-rendered suite sharing a process with "
                "another renderer): check env.render() on its own. Warned once per wrapper.",
                ConstantFrameWarning,
                stacklevel=4,
            )
