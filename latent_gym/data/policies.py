"""Env construction, per-episode seeding and data-collection policies for each env family.

Two families: Gymnasium ids (latent_gym tasks, or any registered env with pixels or
``render_mode="rgb_array"``) and Meta-World MT1 (``--env Meta-World/MT1 --task pick-place-v3``),
whose seeding and scripted policies work differently.
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from latent_gym.envs.rendering import gymnasium_render

POLICIES = ("expert", "random")
METAWORLD_MT1 = "Meta-World/MT1"


class RandomPolicy:
    """Uniform samples of the action space from a generator seeded per episode."""

    def __init__(self, action_space: gym.Space, seed: int):
        self.space = copy.deepcopy(action_space)
        self.space.seed(seed)

    def __call__(self, obs) -> np.ndarray:
        return self.space.sample()


class MetaworldExpert:
    """Meta-World's scripted policy for a task, plus seeded Gaussian noise (std ``noise``)."""

    def __init__(self, task: str, noise: float, seed: int):
        from metaworld.policies import ENV_POLICY_MAP

        if task not in ENV_POLICY_MAP:
            raise ValueError(f"Meta-World has no scripted policy for task {task!r}; tasks: {sorted(ENV_POLICY_MAP)}")
        self.policy = ENV_POLICY_MAP[task]()
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs) -> np.ndarray:
        action = np.asarray(self.policy.get_action(obs), dtype=np.float64)
        if self.noise > 0:
            action = action + self.noise * self.rng.standard_normal(action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


class MetaworldConventions(gym.Wrapper):
    """Meta-World in latent_gym's conventions: upright frames and seeded resets.

    Meta-World renders its cameras upside down, and ignores ``reset(seed=...)`` (its initial
    state then depends on what ran before): its own ``seed()`` reseeds the task choice and the env.
    """

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.env.unwrapped.seed(seed)
        return self.env.reset(seed=seed, options=options)

    def render(self):
        frame = gymnasium_render(self.env)
        return None if frame is None else np.ascontiguousarray(frame[::-1])


class EnvFamily:
    """How to make, seed and drive the envs of one family."""

    success_key = "is_success"

    record_state: bool = False
    """Make the env with ``obs_type="pixels_state"`` so the recording holds the state vector."""

    def __init__(self, env_id: str, task: str | None, image_size: int, camera: str | None):
        self.env_id, self.task, self.image_size, self.camera = env_id, task, image_size, camera

    @property
    def task_id(self) -> str:
        # "module:Id" ids import a module first; the task is the id itself.
        return self.env_id.split(":")[-1]

    def make(self, seed: int) -> gym.Env:
        kwargs = {"image_size": self.image_size}
        if self.camera is not None:
            kwargs["cameras"] = self.camera
        if self.record_state:
            kwargs["obs_type"] = "pixels_state"
        from latent_gym.envs.registration import EnvKwargsError, make_env

        try:
            return make_env(self.env_id, **kwargs)
        except EnvKwargsError as error:
            if not error.unknown:
                raise
            if self.record_state:
                raise ValueError(
                    f"record_state needs an env with obs_type='pixels_state' (latent_gym tasks); {self.env_id} has none"
                ) from error
        # Envs that know no image_size/cameras arguments: render, and let the recorder resize.
        return gym.make(self.env_id, render_mode="rgb_array")

    def policy(self, kind: str, env: gym.Env, noise: float, seed: int, style: str = "human") -> Callable:
        if kind == "random":
            return RandomPolicy(env.action_space, seed)
        from latent_gym.envs import make_expert

        try:
            expert = make_expert(env, noise, style=style)
        except TypeError as error:
            raise ValueError(f"{error}; use --policy random for {self.env_id}") from None
        return seed_expert(expert, seed)


def has_scripted_expert(env_id: str) -> bool:
    """Whether ``policy="expert"`` can collect on ``env_id``: :func:`latent_gym.envs.make_expert` finds
    a ``make_expert`` on its env (latent_gym's tasks, the Meta-World adapter). An env class is asked
    without making an env; an env made by a function (the third-party adapters) is made once."""
    from latent_gym.envs import make_expert
    from latent_gym.envs.registration import env_creator

    creator = env_creator(env_id)
    if inspect.isclass(creator):
        return callable(getattr(creator, "make_expert", None))
    env = gym.make(env_id)
    try:
        make_expert(env)
    except TypeError:
        return False
    finally:
        env.close()
    return True


def seed_expert(expert: Callable, seed: int) -> Callable:
    """Reset ``expert`` for a new episode, seeding its action noise where its reset takes a seed
    (so reruns and --resume reproduce the episode); returns it."""
    reset = getattr(expert, "reset", None)
    if reset is not None:
        reset(seed=seed) if "seed" in inspect.signature(reset).parameters else reset()
    return expert


class MetaworldFamily(EnvFamily):
    """Meta-World MT1: one task, rendered from a named camera, seeded through ``env.seed``."""

    success_key = "success"
    default_camera = "corner"

    def __init__(self, env_id: str, task: str | None, image_size: int, camera: str | None):
        if not task:
            raise ValueError(f"{METAWORLD_MT1} needs a task, e.g. --task pick-place-v3")
        super().__init__(env_id, task, image_size, camera or self.default_camera)

    @property
    def task_id(self) -> str:
        return self.task

    def make(self, seed: int) -> gym.Env:
        import metaworld  # noqa: F401  (registers the Meta-World ids)

        # The seed fixes MT1's list of 50 task variations; each episode then picks one with env.seed.
        env = gym.make(
            METAWORLD_MT1,
            env_name=self.task,
            seed=seed,
            render_mode="rgb_array",
            camera_name=self.camera,
            width=self.image_size,
            height=self.image_size,
        )
        return MetaworldConventions(env)

    def policy(self, kind: str, env: gym.Env, noise: float, seed: int, style: str = "human") -> Callable:
        if kind == "random":
            return RandomPolicy(env.action_space, seed)
        return MetaworldExpert(self.task, noise, seed)  # Meta-World's own policy has one pace


def env_family(env_id: str, task: str | None, image_size: int, camera: str | None) -> EnvFamily:
    """The family that knows how to drive ``env_id``."""
    if env_id == METAWORLD_MT1:
        return MetaworldFamily(env_id, task, image_size, camera)
    if task:
        raise ValueError(f"--task is only for {METAWORLD_MT1}; {env_id!r} is a single task, got task {task!r}")
    return EnvFamily(env_id, task, image_size, camera)
