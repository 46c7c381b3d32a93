"""Announcing a frozen stand-in (random-conv features for DINOv2, OpenCV flow for RAFT).

A stand-in keeps a model runnable without weights, but its results are not those of the
pretrained component it replaces. The first time a process builds one, it says so, naming the
stand-in and what to pass for the real one; the resolved choice is also recorded in the
checkpoint and the score tables (:meth:`latent_gym.lam.LAMConfig.resolved_components`).
"""

from __future__ import annotations

import warnings

from latent_gym.lam.config import STAND_INS


class StandInWarning(UserWarning):
    """A frozen component runs in place of the pretrained one (filter this category to silence it)."""


_HOW_TO_GET_THE_REAL_ONE = {
    "random_conv": "pass dinov2_weights=<a local DINOv2 state-dict file or torch.hub repo directory> "
    "(latent-gym train-lam: --lam.dinov2-weights PATH)",
    "dis": "pass flow_backend='raft' and raft_weights=<a local torchvision RAFT state-dict file> "
    "(latent-gym train-lam: --lam.flow-backend raft --lam.raft-weights PATH)",
}
_HOW_TO_GET_THE_REAL_ONE["farneback"] = _HOW_TO_GET_THE_REAL_ONE["dis"]

_WHAT_IT_IS = {
    "random_conv": "'dino' feature deltas come from a frozen random conv net (feature_encoder='random_conv')",
    "dis": "optical flow comes from OpenCV DIS (flow_backend='dis')",
    "farneback": "optical flow comes from OpenCV Farneback (flow_backend='farneback')",
}

_announced: set[str] = set()


def announce_stand_in(name: str) -> None:
    """Warn once per process that stand-in ``name`` (a key of ``STAND_INS``) is used."""
    if name in _announced:
        return
    _announced.add(name)
    warnings.warn(
        f"latent_gym: {_WHAT_IT_IS[name]}, a stand-in for {STAND_INS[name]}: results are not "
        f"{STAND_INS[name]} results (checkpoints and score tables record it). For the real one, "
        f"{_HOW_TO_GET_THE_REAL_ONE[name]}.",
        StandInWarning,
        stacklevel=3,
    )
