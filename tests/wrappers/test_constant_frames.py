"""The shared constant-frame watch of RecordFramePairs, AnnotateLatentActions and ScoreLatentActions."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

from fakes import BLACKOUT_ENV_ID, BlackoutPatchEnv, PatchEnv
from latent_gym.wrappers._constant_frames import ConstantFrameWarning, ConstantFrameWatch, constant_frames, env_name


def frames(*values):
    """(N, 4, 4, 3) frames: a number is a constant frame of that value, None a non-constant one."""
    out = []
    for value in values:
        frame = np.full((4, 4, 3), 0 if value is None else value, np.uint8)
        if value is None:
            frame[1, 2] = (200, 10, 10)
        out.append(frame)
    return np.stack(out)


def test_constant_means_every_pixel_equal_whatever_the_colour():
    assert constant_frames(frames(0, 255, None)).tolist() == [True, True, False]
    coloured = np.zeros((1, 4, 4, 3), np.uint8)
    coloured[..., 0] = 90  # one colour everywhere: still blank
    assert constant_frames(coloured).tolist() == [True]


def test_warns_once_after_real_frames_and_never_for_an_env_constant_from_the_start():
    watch = ConstantFrameWatch(PatchEnv(), "SomeWrapper")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        watch.check(frames(0))  # constant from the start (a blank scene): no warning
        watch.check(frames(0))
        watch.check(frames(None))
    with pytest.warns(ConstantFrameWarning, match=r"SomeWrapper: env PatchEnv gave a constant frame \(every pixel \(0, 0, 0\)\)"):
        watch.check(frames(0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        watch.check(frames(None))
        watch.check(frames(0))  # once per watch


def test_sub_envs_are_watched_apart_and_named():
    vector = gym.vector.SyncVectorEnv([lambda: PatchEnv() for _ in range(3)])
    try:
        watch = ConstantFrameWatch(vector, "VectorWrapper", num_envs=3)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            watch.check(frames(None, 0, None))
            watch.check(frames(None, 0, None))  # sub-env 1 has never given a real frame
        with pytest.warns(ConstantFrameWarning, match=r"SyncVectorEnv of PatchEnv \(sub-env 2\)"):
            watch.check(frames(None, 0, 7))
    finally:
        vector.close()


def test_env_name_gives_the_spec_id_and_class():
    env = gym.make(BLACKOUT_ENV_ID)
    assert env_name(env) == f"{BLACKOUT_ENV_ID} ({BlackoutPatchEnv.__name__})"
    assert env_name(PatchEnv()) == "PatchEnv"
