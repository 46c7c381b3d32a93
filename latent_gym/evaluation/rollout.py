"""The closed-loop rollout: a list of seeds run through a vector env, each seed exactly once.

How the seeds reach the sub-envs: the vector env is made with autoreset off
(``AutoresetMode.DISABLED``), so nothing resets behind the evaluator's back and there is no
NEXT_STEP "reset step" whose action is thrown away. The first ``num_envs`` seeds start the
sub-envs (``envs.reset(seed=[...])``); whenever sub-envs finish, only they are reset
(``options={"reset_mask": done}``), each with the next seed of the list. Once the list is used up,
finished sub-envs are reset without a seed and keep stepping (a vector env steps all of them),
but they run no episode of the list and nothing they do is counted. So episode ``i`` always
starts from ``seeds[i]``, whichever sub-env runs it and however many there are, and a
deterministic agent gets the same per-episode results with any ``num_envs``.

The agent follows stable-baselines3's ``predict`` signature (see :class:`Agent`); its
``episode_start`` is True for the sub-envs that were just reset (all of them on the first call).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from latent_gym.evaluation.results import EpisodeResult


@runtime_checkable
class Agent(Protocol):
    """What the evaluator drives: stable-baselines3's ``predict``.

    Optional methods, used when present:

    - ``reset()``: called once before an evaluation (of each task) starts;
    - ``set_instructions(list[str])``: each sub-env's language instruction (``info["instruction"]``
      at its reset, '' when the env has none), called after the first reset and again whenever a
      sub-env is reset;
    - ``env_kwargs() -> dict``: ``gym.make`` kwargs the agent needs (e.g. ``{"obs_type": "pixels",
      "image_size": 64}``); kwargs the caller gives override them.
    """

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False) -> tuple[Any, Any]: ...


def agent_description(agent: Any) -> dict[str, Any]:
    """``{"class": "module.Name"}`` of the agent, recorded with its results."""
    kind = type(agent)
    return {"class": f"{kind.__module__}.{kind.__qualname__}"}


def _masked(info: dict, key: str, num_envs: int, default) -> np.ndarray:
    """``info[key]`` of a vector env (Gymnasium's ``info["_key"]`` mask applied), ``default`` where absent."""
    values = np.full(num_envs, default, dtype=object if isinstance(default, str) else type(default))
    if key in info:
        mask = np.asarray(info.get(f"_{key}", np.ones(num_envs, dtype=bool)), dtype=bool)
        values[mask] = np.asarray(info[key])[mask]
    return values


class _Instructions:
    """Each sub-env's current instruction, handed to ``agent.set_instructions`` when they change."""

    def __init__(self, agent: Any, num_envs: int):
        self.setter = getattr(agent, "set_instructions", None)
        self.current = [""] * num_envs

    def update(self, info: dict, mask: np.ndarray) -> None:
        texts = _masked(info, "instruction", len(self.current), "")
        for k in np.flatnonzero(mask):
            self.current[k] = str(texts[k] or "")
        if self.setter is not None:
            self.setter(list(self.current))


def run_episodes(
    agent: Agent,
    envs: gym.vector.VectorEnv,
    seeds: Sequence[int],
    videos=None,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> tuple[list[EpisodeResult], float]:
    """Run one episode per seed in ``envs`` (made with ``autoreset_mode=AutoresetMode.DISABLED``).

    ``videos`` (an :class:`~latent_gym.evaluation.video.EpisodeVideos` of ``envs``) films the first episodes;
    ``on_episode`` is called with each result as its episode ends (a progress bar). Returns the
    results in seed order and the wall-clock seconds the rollouts took.
    """
    mode = envs.metadata.get("autoreset_mode")
    if mode != AutoresetMode.DISABLED:
        raise ValueError(
            f"run_episodes needs a vector env made with autoreset_mode=AutoresetMode.DISABLED, got {mode!r} "
            "(under autoreset a sub-env would start an episode with a seed nobody chose)"
        )
    seeds = [int(seed) for seed in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one episode")
    n = envs.num_envs
    next_episode = 0
    episode_of = np.full(n, -1)  # episode index each sub-env runs; -1: idle (not counted)

    def assign(mask: np.ndarray) -> list[int | None]:
        nonlocal next_episode
        reset_seeds: list[int | None] = [None] * n
        for k in np.flatnonzero(mask):
            if next_episode < len(seeds):
                episode_of[k], reset_seeds[k] = next_episode, seeds[next_episode]
                next_episode += 1
            else:
                episode_of[k] = -1
        return reset_seeds

    instructions = _Instructions(agent, n)
    sum_reward, max_reward = np.zeros(n), np.full(n, -np.inf)
    length, success = np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
    results: dict[int, EpisodeResult] = {}
    started = time.perf_counter()

    def begin(mask: np.ndarray, info: dict) -> None:
        sum_reward[mask], max_reward[mask], length[mask], success[mask] = 0.0, -np.inf, 0, False
        if videos is not None:
            for k in np.flatnonzero(mask):
                if episode_of[k] >= 0:
                    videos.start(int(k), int(episode_of[k]), info, instructions.current[k])

    everyone = np.ones(n, dtype=bool)
    reset_seeds = assign(everyone)
    if videos is not None:
        videos.film(episode_of)  # before the reset, so the filmed sub-envs render their reset frame
    obs, info = envs.reset(seed=reset_seeds)
    instructions.update(info, everyone)
    begin(everyone, info)
    episode_start, state = everyone.copy(), None
    while len(results) < len(seeds):
        action, state = agent.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        obs, reward, terminated, truncated, info = envs.step(action)
        reward = np.asarray(reward, dtype=np.float64)
        sum_reward += reward
        max_reward = np.maximum(max_reward, reward)
        length += 1
        success |= _masked(info, "is_success", n, False).astype(bool)
        if videos is not None:
            videos.add(info, length, success)
        done = np.logical_or(terminated, truncated)
        episode_start = done
        if not done.any():
            continue
        for k in np.flatnonzero(done & (episode_of >= 0)):
            ix = int(episode_of[k])
            results[ix] = EpisodeResult(
                episode_ix=ix,
                seed=seeds[ix],
                success=bool(success[k]),
                sum_reward=float(sum_reward[k]),
                max_reward=float(max_reward[k]),
                length=int(length[k]),
                instruction=instructions.current[k],
            )
            if videos is not None:
                videos.finish(int(k), results[ix])
            if on_episode is not None:
                on_episode(results[ix])
        if len(results) == len(seeds):
            break
        reset_seeds = assign(done)
        if videos is not None:
            videos.film(episode_of)
        obs, info = envs.reset(seed=reset_seeds, options={"reset_mask": done})
        instructions.update(info, done)
        begin(done, info)
    return [results[ix] for ix in range(len(seeds))], time.perf_counter() - started
