"""MuJoCo tasks of latent_gym (installed as ``latent_gym.envs``)."""

from __future__ import annotations

import gymnasium as gym

from latent_gym.config_checks import check_choice
from latent_gym.envs.registration import register_all_envs

__all__ = ["EXPERT_STYLES", "make_expert", "register_all_envs"]


EXPERT_STYLES = ("human", "fast")
"""Expert paces: "human" = smooth teleoperation-speed motion with pauses (the default for
collection), "fast" = straight at each waypoint at the action limit (the original experts)."""


def make_expert(env: gym.Env, noise: float = 0.0, style: str = "human"):
    """Scripted expert for a latent_gym task.

    Returns a policy with ``reset()`` and ``__call__(obs) -> action``. It may read privileged
    simulator state from ``env.unwrapped``. ``noise`` is the standard deviation of Gaussian
    noise added to each action in the normalized action range (clipped to the action space),
    for diverse data. ``style`` is one of ``EXPERT_STYLES``.

    The ``make_expert(noise, style)`` that builds it is looked up through the wrappers: on the
    task (latent_gym's tasks) or on a wrapper (the Meta-World adapter of ``latent_gym.third_party``).
    """
    if noise < 0 or noise != noise:
        raise ValueError(f"noise must be a non-negative number, got {noise!r}")
    check_choice("style", style, EXPERT_STYLES)
    try:
        factory = env.get_wrapper_attr("make_expert")
    except AttributeError:
        name = type(env.unwrapped).__name__
        raise TypeError(f"{name} has no scripted expert; latent_gym tasks define make_expert(noise, style)") from None
    return factory(noise=noise, style=style)
