"""Third-party suites in the form latent_gym's wrappers expect.

Each ``make_*`` returns a Gymnasium env whose observation is ``{"pixels": HxWx3 uint8 of side
image_size, "state": the suite's own observation}`` and whose info has a bool
``"is_success"``, so ``AnnotateLatentActions``, ``ScoreLatentActions``, ``LatentActionSpace``
and ``RecordFramePairs`` treat it like a latent_gym task:

- :func:`make_metaworld`: Meta-World ``Meta-World/MT1`` (frames flipped upright; ``reset(seed=s)``
  gives the same initial state whatever ran before; success from ``info["success"]``); its
  scripted policies are ``metaworld.policies.ENV_POLICY_MAP``.
- :func:`make_franka_kitchen`: gymnasium-robotics ``FrankaKitchen-v1`` (success when every
  task in ``tasks_to_complete`` is done; fast render settings).
- :func:`make_gym_aloha`: gym-aloha ``gym_aloha/AlohaTransferCube-v0`` (its 480x640 ``top``
  image resized to a square; gym-aloha's own obs size arguments are ignored by its renderer).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from latent_gym.config_checks import is_int
from latent_gym.envs.rendering import forget_at_exit, gymnasium_mujoco_renderer, gymnasium_render, release_at_exit
from latent_gym.frames import resize_frames


def _import(module: str, package: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise ImportError(f"{module} is not importable ({error}); install it with `pip install {package}`") from error


def _check_arguments(maker: str, image_size: Any, **named: tuple[Any, type | tuple[type, ...]]) -> None:
    """Name a bad argument of ``maker`` here, before the suite fails on it somewhere deep inside."""
    if not is_int(image_size, 8):
        raise ValueError(f"{maker}: image_size must be an integer >= 8, got {image_size!r}")
    for name, (value, kind) in named.items():
        if isinstance(value, bool) or not isinstance(value, kind):
            expected = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
            raise TypeError(f"{maker}: {name} must be {expected}, got {value!r} ({type(value).__name__})")


class SquarePixelObservation(gym.Wrapper):
    """Observation -> ``{"pixels": square uint8 frame, "state": state}``, info gains ``is_success``.

    Args:
        env: the suite's env.
        image_size: side of the square frames.
        frame: obs -> HxWx3 frame of the current state (may call ``env.render()``).
        state: obs -> the state entry, with ``state_space`` its space.
        success: info -> bool.
    """

    def __init__(self, env: gym.Env, image_size: int, frame: Callable[[Any], np.ndarray], state: Callable[[Any], Any],
                 state_space: spaces.Space, success: Callable[[dict], bool]):  # fmt: skip
        super().__init__(env)
        _check_arguments("SquarePixelObservation", image_size)
        self.image_size = image_size
        self._frame, self._state, self._success = frame, state, success
        pixels = spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.observation_space = spaces.Dict({"pixels": pixels, "state": state_space})
        self._last_frame: np.ndarray | None = None
        self._gl_owner = None

    def _observe(self, obs) -> dict:
        self._last_frame = resize_frames(np.ascontiguousarray(self._frame(obs)), self.image_size)[0]
        if self._gl_owner is None:
            # Gymnasium's renderer makes its GL context on the first frame; freeing it during interpreter
            # teardown prints EGL tracebacks, so close it at exit (see latent_gym.envs.rendering).
            self._gl_owner = gymnasium_mujoco_renderer(self.env)
            if self._gl_owner is not None:
                release_at_exit(self._gl_owner)
        return {"pixels": self._last_frame, "state": self._state(obs)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observe(obs), {**info, "is_success": bool(self._success(info))}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observe(obs), reward, terminated, truncated, {**info, "is_success": bool(self._success(info))}

    def render(self):
        """The current square frame (what ``obs["pixels"]`` holds)."""
        return self._last_frame

    def close(self):
        if self._gl_owner is not None:
            forget_at_exit(self._gl_owner)
        super().close()


def make_metaworld(task: str = "pick-place-v3", image_size: int = 64, camera: str = "corner", seed: int = 0) -> gym.Env:
    """Meta-World MT1 ``task``; ``seed`` fixes MT1's 50 task variations (see data.policies)."""
    _check_arguments("make_metaworld", image_size, task=(task, str), camera=(camera, str), seed=(seed, int))
    _import("metaworld", "metaworld==3.1.1")
    from latent_gym.data.policies import MetaworldConventions

    env = MetaworldConventions(gym.make("Meta-World/MT1", env_name=task, seed=seed, render_mode="rgb_array",
                                        camera_name=camera, width=image_size, height=image_size))  # fmt: skip
    return SquarePixelObservation(
        env, image_size, frame=lambda _: env.render(), state=lambda obs: np.array(obs, copy=True),
        state_space=env.observation_space, success=lambda info: bool(info.get("success", 0.0)),
    )  # fmt: skip


def make_franka_kitchen(tasks: tuple[str, ...] = ("microwave",), image_size: int = 64) -> gym.Env:
    """gymnasium-robotics FrankaKitchen-v1 with ``tasks_to_complete=tasks``."""
    _check_arguments("make_franka_kitchen", image_size, tasks=(tasks, (tuple, list)))
    if not tasks or not all(isinstance(task, str) for task in tasks):
        raise TypeError(f"make_franka_kitchen: tasks must be a non-empty sequence of task names, got {tasks!r}")
    robotics = _import("gymnasium_robotics", "gymnasium-robotics==1.4.2")
    gym.register_envs(robotics)
    env = gym.make("FrankaKitchen-v1", tasks_to_complete=list(tasks), render_mode="rgb_array",
                   width=image_size, height=image_size)  # fmt: skip
    # Shadow map and multisampling dominate CPU rendering; the renderer is created lazily after this.
    env.unwrapped.model.vis.quality.shadowsize = 0
    env.unwrapped.model.vis.quality.offsamples = 0
    return SquarePixelObservation(
        env, image_size, frame=lambda _: gymnasium_render(env), state=lambda obs: np.array(obs["observation"], copy=True),
        state_space=env.observation_space["observation"],
        success=lambda info: "tasks_to_complete" in info and len(info["tasks_to_complete"]) == 0,
    )  # fmt: skip


def make_gym_aloha(env_id: str = "gym_aloha/AlohaTransferCube-v0", image_size: int = 64) -> gym.Env:
    """gym-aloha with its ``top`` camera as square pixels and the 14 joint positions as state."""
    _check_arguments("make_gym_aloha", image_size, env_id=(env_id, str))
    _import("gym_aloha", "gym-aloha==0.1.5")
    env = gym.make(env_id, obs_type="pixels_agent_pos")
    return SquarePixelObservation(
        env, image_size, frame=lambda obs: obs["pixels"]["top"], state=lambda obs: np.array(obs["agent_pos"], copy=True),
        state_space=env.observation_space["agent_pos"], success=lambda info: bool(info.get("is_success", False)),
    )  # fmt: skip


_MAKERS: dict[str, Callable[..., gym.Env]] = {
    "metaworld": make_metaworld,
    "franka_kitchen": make_franka_kitchen,
    "gym_aloha": make_gym_aloha,
}
SUITES = tuple(_MAKERS)
"""Names :func:`make_third_party_env` accepts."""


def make_third_party_env(suite: str, image_size: int = 64, **kwargs: Any) -> gym.Env:
    """``make_<suite>(image_size=..., **kwargs)`` for a suite in :data:`SUITES`."""
    if suite not in _MAKERS:
        raise ValueError(f"suite must be one of {SUITES}, got {suite!r}")
    return _MAKERS[suite](image_size=image_size, **kwargs)


def scripted_or_random_policy(
    suite: str, env: gym.Env, seed: int = 0, task: str = "pick-place-v3"
) -> Callable[[dict], np.ndarray]:
    """Meta-World's scripted policy for ``task`` (it reads obs["state"]); uniform actions elsewhere."""
    if suite == "metaworld":
        from latent_gym.data.policies import MetaworldExpert

        expert = MetaworldExpert(task, noise=0.1, seed=seed)
        return lambda obs: expert(obs["state"])
    space = env.action_space
    space.seed(seed)
    return lambda obs: space.sample()
