"""Named evaluation suites: fixed (task id, env kwargs, seed list) entries, like LIBERO's fixed initial states.

    from latent_gym.suites import get_suite, list_suites

    suite = get_suite("franka-10")
    for entry in suite.entries:
        env = entry.make(image_size=128)       # gym.make(entry.env_id, **entry.kwargs, image_size=128)
        for seed in entry.seeds:
            obs, info = env.reset(seed=seed)   # info["instruction"]: what the policy is told
            ...

Suites are built from the task lists (``FRANKA_TASKS``, ``ALOHA_TASKS``) when asked for, so tasks
added there join them without editing this file. Evaluation seeds start at :data:`EVAL_SEED_START`,
far from the seeds ``latent-gym collect`` trains on (``--seed`` 0 upwards).

| suite | entries | seeds per entry |
|---|---|---|
| ``franka-10`` | every Franka task, unperturbed (>= 10 tasks) | 50 |
| ``franka-long`` | the Franka tasks that chain sub-tasks (``long_horizon = True``; >= 1) | 50 |
| ``franka-10-plus`` | every Franka task under each of the 7 perturbation axes at levels 1, 2, 3 | 10 |
| ``aloha-8-easy`` | every ALOHA task, unperturbed (>= 8 tasks) | 50 |
| ``aloha-8-hard`` | every ALOHA task with clutter and randomized appearance (:data:`HARD_KWARGS`) | 50 |
| ``aloha-8-plus`` | every ALOHA task under each of the 7 axes at levels 1, 2, 3 | 10 |
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import gymnasium as gym

from latent_gym.envs.perturbations import AXES, MAX_LEVEL, levels_from_kwargs
from latent_gym.envs.registration import NAMESPACE, make_env

EVAL_SEED_START = 1_000_000
"""First evaluation seed of every suite (training data uses seeds from 0)."""
EPISODES_PER_TASK = 50
"""Seeds per entry of the unperturbed and hard suites (LIBERO evaluates 50 initial states per task)."""
EPISODES_PER_PERTURBATION = 10
"""Seeds per (task, axis, level) entry of the ``-plus`` suites."""
HARD_KWARGS: Mapping[str, int] = MappingProxyType({"layout": 2, "light": 2, "background": 3})
"""The ``aloha-8-hard`` setting, as RoboTwin 2.0's domain randomization: clutter (4 distractors,
objects moved <= 2 cm), randomized lights and random table/wall/floor colours and textures."""


class UnknownSuiteError(KeyError):
    """Raised by :func:`get_suite` for a name that is not a suite."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


@dataclass(frozen=True)
class SuiteEntry:
    """One task setting of a suite: what to ``gym.make`` and which seeds to reset it with."""

    env_id: str
    """Registered Gymnasium id, e.g. ``latent_gym/FrankaLiftCube-v0``."""
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    """Env kwargs (perturbation levels); read-only."""
    seeds: tuple[int, ...] = ()
    """Reset seeds, one episode each, in order."""
    label: str = ""
    """Short description of the setting (``"light=2"``, ``"default"``)."""

    def __post_init__(self):
        if not isinstance(self.env_id, str) or not self.env_id.startswith(f"{NAMESPACE}/"):
            raise ValueError(f"env_id must be a {NAMESPACE}/ id, got {self.env_id!r}")
        if not self.seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds):
            raise ValueError(f"seeds must be a non-empty tuple of integers >= 0, got {self.seeds!r}")
        levels_from_kwargs(dict(self.kwargs))  # named ValueError on a bad level
        object.__setattr__(self, "kwargs", MappingProxyType(dict(self.kwargs)))
        object.__setattr__(self, "seeds", tuple(self.seeds))
        object.__setattr__(self, "label", self.label or _label(self.kwargs))

    def __hash__(self) -> int:
        return hash((self.env_id, tuple(sorted(self.kwargs.items())), self.seeds, self.label))

    def make(self, **overrides: Any) -> gym.Env:
        """``gym.make(env_id, **kwargs, **overrides)`` (overrides such as ``image_size``, ``obs_type``; a bad one is named)."""
        return make_env(self.env_id, **{**self.kwargs, **overrides})


@dataclass(frozen=True)
class Suite:
    """A named list of entries an evaluator runs."""

    name: str
    """The suite's name (``get_suite(name)``)."""
    description: str
    """One sentence on what it measures."""
    entries: tuple[SuiteEntry, ...]
    """Task settings with their seeds."""
    min_tasks: int
    """Documented number of distinct tasks the suite has at least."""

    @property
    def task_ids(self) -> tuple[str, ...]:
        """Distinct env ids in entry order."""
        return tuple(dict.fromkeys(entry.env_id for entry in self.entries))

    @property
    def num_episodes(self) -> int:
        """Episodes in one pass over the suite."""
        return sum(len(entry.seeds) for entry in self.entries)


def _label(kwargs: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(kwargs.items())) or "default"


def _seeds(count: int) -> tuple[int, ...]:
    return tuple(range(EVAL_SEED_START, EVAL_SEED_START + count))


def _franka_ids() -> list[str]:
    from latent_gym.envs.franka import FRANKA_TASKS

    return [f"{NAMESPACE}/{name}" for name, _, _ in FRANKA_TASKS]


def _aloha_ids() -> list[str]:
    from latent_gym.envs.aloha import ALOHA_TASKS

    return [f"{NAMESPACE}/{name}" for name, _, _ in ALOHA_TASKS]


def _task_class(env_id: str) -> type:
    import latent_gym  # noqa: F401  (registers the ids)

    entry_point = gym.spec(env_id).entry_point
    return gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point


def _plain(ids: list[str], kwargs: Mapping[str, int] | None = None) -> tuple[SuiteEntry, ...]:
    return tuple(SuiteEntry(env_id, dict(kwargs or {}), _seeds(EPISODES_PER_TASK)) for env_id in ids)


def _plus(ids: list[str]) -> tuple[SuiteEntry, ...]:
    return tuple(
        SuiteEntry(env_id, {axis: level}, _seeds(EPISODES_PER_PERTURBATION))
        for env_id in ids for axis in AXES for level in range(1, MAX_LEVEL + 1)
    )  # fmt: skip


_SUITES: dict[str, tuple[str, int, Callable[[], tuple[SuiteEntry, ...]]]] = {
    "franka-10": ("every Franka task, unperturbed (LIBERO-style multi-task suite)", 10, lambda: _plain(_franka_ids())),
    "franka-long": (
        "the Franka tasks that chain sub-tasks (LIBERO-Long style)",
        1,
        lambda: _plain([i for i in _franka_ids() if getattr(_task_class(i), "long_horizon", False)]),
    ),
    "franka-10-plus": (
        "every Franka task under each of the seven perturbation axes at levels 1-3 (LIBERO-Plus style, zero-shot)",
        10,
        lambda: _plus(_franka_ids()),
    ),
    "aloha-8-easy": ("every ALOHA task, unperturbed (RoboTwin 2.0 easy)", 8, lambda: _plain(_aloha_ids())),
    "aloha-8-hard": (
        "every ALOHA task with clutter and randomized lights and background (RoboTwin 2.0 hard)",
        8,
        lambda: _plain(_aloha_ids(), HARD_KWARGS),
    ),
    "aloha-8-plus": (
        "every ALOHA task under each of the seven perturbation axes at levels 1-3 (zero-shot)",
        8,
        lambda: _plus(_aloha_ids()),
    ),
}


def list_suites() -> list[str]:
    """Names of every suite, in documentation order."""
    return list(_SUITES)


def get_suite(name: str) -> Suite:
    """The suite called ``name``; :class:`UnknownSuiteError` (a KeyError) naming the choices otherwise."""
    if name not in _SUITES:
        raise UnknownSuiteError(f"unknown suite {name!r}; suites: {', '.join(_SUITES)}")
    description, min_tasks, build = _SUITES[name]
    return Suite(name=name, description=description, entries=build(), min_tasks=min_tasks)


__all__ = [
    "EVAL_SEED_START",
    "HARD_KWARGS",
    "Suite",
    "SuiteEntry",
    "UnknownSuiteError",
    "get_suite",
    "list_suites",
]
