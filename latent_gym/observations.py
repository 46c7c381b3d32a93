"""Observation keys across conventions: latent_gym's ``state`` and LeRobot / gym-aloha's ``agent_pos``.

A task made with ``obs_type="pixels_state"`` observes ``{"pixels", "state"}``; with
``obs_type="pixels_agent_pos"`` (LeRobot's name) ``{"pixels", "agent_pos"}``, the same vector.
Everything that reads the proprioceptive state of a dict observation reads it through
:func:`observed_state`, so both conventions pass through every wrapper, evaluation and policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

STATE_KEY_BY_OBS_TYPE = {"pixels_state": "state", "pixels_agent_pos": "agent_pos"}
"""The dict key of the state vector per ``obs_type`` that observes one beside the pixels."""
PIXEL_OBS_TYPES = ("pixels", *STATE_KEY_BY_OBS_TYPE)
"""The ``obs_type`` values whose observation is a dict with ``pixels`` (and perhaps a state vector)."""
STATE_KEYS = tuple(STATE_KEY_BY_OBS_TYPE.values())
"""Keys of the proprioceptive state in a dict observation, in the order they are looked up."""


def observed_state(obs: Any) -> np.ndarray | None:
    """The state vector of a dict observation (``state`` or ``agent_pos``), or None when it has none."""
    if not isinstance(obs, dict):
        return None
    for key in STATE_KEYS:
        value = obs.get(key)
        if isinstance(value, np.ndarray):
            return value
    return None
