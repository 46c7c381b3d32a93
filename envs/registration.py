"""Registers every latent_gym task id with Gymnasium, and checks the kwargs an env id is made with."""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import gymnasium as gym

NAMESPACE = "latent_gym"

MAKE_KWARGS = ("max_episode_steps", "disable_env_checker", "render_mode")
"""Kwargs ``gym.make`` reads itself (its TimeLimit, env checker and render wrappers), whatever the constructor takes."""


class EnvKwargsError(ValueError):
    """An env kwarg the env does not take, or one whose value its constructor cannot use."""

    def __init__(self, message: str, unknown: tuple[str, ...] = ()):
        super().__init__(message)
        self.unknown = unknown
        """The names the env does not take (empty for a value of the wrong type)."""


def _register(task_specs: list[tuple[str, str, int]]) -> None:
    for name, entry_point, max_episode_steps in task_specs:
        env_id = f"{NAMESPACE}/{name}"
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)


def register_all_envs() -> None:
    """Register all task ids (idempotent). Each suite lists its own ids."""
    from latent_gym.envs.aloha import ALOHA_TASKS
    from latent_gym.envs.franka import FRANKA_TASKS

    _register(FRANKA_TASKS)
    _register(ALOHA_TASKS)


def env_creator(env_id: str) -> Any:
    """The class or function ``gym.make(env_id)`` calls (an unknown id raises ``gym.error.Error``)."""
    module, _, name = env_id.rpartition(":")  # "module:Id" registers Id by importing module, as in gym.make
    if module:
        importlib.import_module(module)
    entry_point = gym.spec(name).entry_point
    return gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point


def env_kwarg_names(env_id: str) -> tuple[str, ...] | None:
    """The kwargs ``gym.make(env_id, ...)`` accepts, sorted; None when that cannot be told (an entry point taking ``**kwargs``).

    A class's ``**kwargs`` are followed up its bases (a task passes them on to ``MujocoTaskEnv``).
    """
    creator = env_creator(env_id)
    if inspect.isclass(creator):
        functions = [vars(klass)["__init__"] for klass in creator.__mro__[:-1] if "__init__" in vars(klass)]  # [:-1]: not object
    else:
        functions = [creator]
    names = set(MAKE_KWARGS)
    for function in functions:
        try:
            parameters = inspect.signature(function).parameters.values()
        except (TypeError, ValueError):  # a builtin or extension type without a signature
            return None
        names.update(p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
        if all(p.kind is not p.VAR_KEYWORD for p in parameters):
            break
    else:
        if not inspect.isclass(creator):
            return None
    names.discard("self")
    return tuple(sorted(names))


def check_env_kwargs(env_id: str, kwargs: Mapping[str, Any]) -> None:
    """Raise :class:`EnvKwargsError` naming ``env_id`` and what it accepts if it takes no kwarg of some name in ``kwargs``."""
    if not kwargs:
        return
    accepted = env_kwarg_names(env_id)
    unknown = sorted(set(kwargs) - set(kwargs if accepted is None else accepted))
    if unknown:
        raise EnvKwargsError(f"{env_id} takes no env kwarg(s) {unknown}; it accepts: {', '.join(accepted)}", tuple(unknown))


@contextmanager
def named_kwarg_errors(env_id: str, kwargs: Mapping[str, Any]) -> Iterator[None]:
    """Turn a TypeError or AttributeError raised while ``env_id`` is made with ``kwargs`` into :class:`EnvKwargsError`.

    With the names checked (:func:`check_env_kwargs`), such an error means a value of the wrong
    type (``cameras=5``, a dict for a config object); without kwargs it is a bug and passes through.
    """
    try:
        yield
    except (TypeError, AttributeError) as error:
        if not kwargs:
            raise
        cause = error.__cause__ or error  # gym.make re-raises the constructor's error with every kwarg appended
        # An entry point taking **kwargs can only say so when called.
        unknown = tuple(name for name in kwargs if f"unexpected keyword argument '{name}'" in str(cause))
        raise EnvKwargsError(f"{env_id} cannot be made with env kwargs {dict(kwargs)}: {cause}", unknown) from error


def make_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make(env_id, **kwargs)`` that names an unknown or wrongly typed kwarg (:class:`EnvKwargsError`)."""
    check_env_kwargs(env_id, kwargs)
    with named_kwarg_errors(env_id, kwargs):
        return gym.make(env_id, **kwargs)


def env_action_shape(env_id: str) -> tuple[int, ...]:
    """The shape of ``env_id``'s action space (the env is made and closed)."""
    env = gym.make(env_id)
    try:
        return tuple(env.action_space.shape)
    finally:
        env.close()
