"""Fakes shared by the tests: tiny pixel envs, a numpy LAM and synthetic moving-square data.

Every fake draws the same thing, a small bright square that the 2-D action moves over a plain
background (:func:`paint_square`), so the tests need no MuJoCo and no trained model. Import them
as ``from fakes import ...`` (pytest puts ``tests/`` on ``sys.path`` through the ``pythonpath``
ini option). Subprocess tests reach the registered ids as ``fakes.envs:FakePixels-v0`` with
``tests/`` on the child's ``PYTHONPATH`` (:func:`fakes.envs.child_env`).

- :mod:`fakes.envs`: ``PatchEnv`` (the wrappers' env), ``BlackoutPatchEnv``, ``FakePixelEnv`` (the
  recording env, with an expert) and helpers to step vector envs of them.
- :mod:`fakes.lam`: ``FakeLAM`` (deterministic IDM/FDM in numpy) and ``tiny_config`` (a real LAM
  small enough to train in a test).
- :mod:`fakes.data`: recorded or in-memory datasets of moving squares.
- :mod:`fakes.policies`: ``tiny_policy`` and ``tiny_stage`` (a real policy small enough to train in a test).
- :mod:`fakes.scripts`: ``run_script`` (an example or benchmark in a child Python).
- :mod:`fakes.signals`: ``signal_at_call`` (a stop signal sent at the k-th call of a function).
"""

from fakes.data import (
    SQUARE_IMAGE_SIZE,
    moving_square_pairs,
    patch_episodes,
    record_fake_episodes,
    to_tensor,
    write_square_recording,
)
from fakes.envs import (
    BLACKOUT_ENV_ID,
    ENV_ID,
    SLOW_ENV_ID,
    BlackoutPatchEnv,
    FakePixelEnv,
    PatchEnv,
    action_sequence,
    child_env,
    paint_square,
    replay_as_sub_env,
    run_vector,
)
from fakes.lam import FakeLAM, tiny_config

__all__ = [
    "BLACKOUT_ENV_ID",
    "ENV_ID",
    "SLOW_ENV_ID",
    "SQUARE_IMAGE_SIZE",
    "BlackoutPatchEnv",
    "FakeLAM",
    "FakePixelEnv",
    "PatchEnv",
    "action_sequence",
    "child_env",
    "moving_square_pairs",
    "paint_square",
    "patch_episodes",
    "record_fake_episodes",
    "replay_as_sub_env",
    "run_vector",
    "tiny_config",
    "to_tensor",
    "write_square_recording",
]
