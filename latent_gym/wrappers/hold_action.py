"""Hold every action for several env steps: an agent that decides every k steps (temporal abstraction).

``HoldAction(env, hold_steps=k)`` steps ``env`` up to k times with the action it is given and
returns the last observation with the summed reward, as skill-based RL holds a latent skill for a
while. Around a :class:`~latent_gym.wrappers.LatentActionSpace` the held action is the latent: it
is decoded again at every env step, from the current frame when the decoder reads o_t. Under one,
or around a physical env, the same physical action is repeated (what holding a latent amounts to
for a decoder that reads no frames).

Why: a step of Gaussian noise in the latent box flips the Franka's binary gripper far more often
than one in the physical box (18% of the steps against 0.5% on LiftCube; docs/latent-action-spaces.md),
and a grasp must survive every step of a lift. An agent that decides every k steps draws its noise
k times less often.
"""

from __future__ import annotations

import gymnasium as gym

from latent_gym.config_checks import check_int


class HoldAction(gym.Wrapper):
    """Step the env ``hold_steps`` times per action, summing the rewards.

    Args:
        env: any single env (wrap the sub-envs of a Gymnasium vector env, e.g. through
            ``gym.make_vec(..., wrappers=[...])`` or the ``hold_steps`` argument of
            ``gym.make("latent_gym/Latent-<Task>-v0", ...)``).
        hold_steps: env steps per action (1: the env's own steps).

    An episode that ends inside a hold ends the step at once (the remaining steps are not taken).
    ``info`` is that of the last env step, with ``info["held_steps"]`` the env steps taken and
    ``info["is_success"]`` (where the env reports it) true if the task was solved at any of them,
    so that an episode counted as solved at any step is counted alike through the wrapper.
    """

    def __init__(self, env: gym.Env, hold_steps: int):
        if isinstance(env, gym.vector.VectorEnv):
            # Sub-envs end at different steps of a hold: each must hold on its own.
            raise TypeError("HoldAction wraps a single env; wrap each sub-env (gym.make_vec(..., wrappers=[...]))")
        check_int("hold_steps", hold_steps)
        super().__init__(env)
        self.hold_steps = hold_steps

    def step(self, action):
        total, solved, held = 0.0, False, 0
        while True:
            obs, reward, terminated, truncated, info = self.env.step(action)
            held += 1
            total += float(reward)
            solved = solved or bool(info.get("is_success", False))
            if terminated or truncated or held == self.hold_steps:
                break
        info = {**info, "held_steps": held}
        if "is_success" in info:
            info["is_success"] = solved
        return obs, total, terminated, truncated, info
