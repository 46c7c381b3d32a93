"""``evaluate`` and ``evaluate_many``: an agent's closed-loop success on fixed seeds, written as LeRobot does.

    from latent_gym.evaluation import evaluate, evaluate_many

    result = evaluate(agent, "latent_gym/FrankaLiftCube-v0", episodes=50, num_envs=4, out="runs/eval")
    result.pc_success, result.aggregated["pc_success_ci95"]     # percent, Wilson 95 % interval
    suite = evaluate_many(agent, "franka-10", episodes=10, out="runs/eval-suite")

``shard=Shard(i, n)`` (:class:`latent_gym.data.Shard`) runs part ``i`` of ``n`` of every task's seeds
(seed index ``k`` goes to shard ``k mod n``) and records the whole list, so
:func:`~latent_gym.evaluation.merging.merge_shards` pools the shards into the unsharded run's results.

Each task's sub-envs are made with ``gym.make_vec`` (async workers are spawned, not forked: a
worker forked after the parent rendered hangs) with autoreset off; :mod:`~latent_gym.evaluation.rollout`
says how the seeds reach them. The env kwargs are, by increasing precedence, ``agent.env_kwargs()``,
the task setting's (a suite entry's perturbation levels) and the caller's ``env_kwargs``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode

from latent_gym.config_checks import check_int, is_int
from latent_gym.evaluation.results import EvalResult, MultiEvalResult, lerobot_task_ids, task_folder
from latent_gym.evaluation.rollout import Agent, agent_description, run_episodes
from latent_gym.evaluation.seeds import EvalShard, EvalTask, eval_seeds, eval_tasks
from latent_gym.evaluation.video import DEFAULT_VIDEO_SIZE, check_video_size
from latent_gym.suites import EPISODES_PER_TASK, EVAL_SEED_START, Suite, SuiteEntry

if TYPE_CHECKING:
    from latent_gym.data.sharding import Shard

VECTORIZATION_MODES = ("async", "sync")
Wrappers = Sequence[Callable[[gym.Env], gym.Env]]


def make_eval_envs(
    env_id: str,
    num_envs: int,
    vectorization_mode: str = "async",
    env_kwargs: Mapping[str, Any] | None = None,
    wrappers: Wrappers | None = None,
    video_size: int | None = None,
) -> gym.vector.VectorEnv:
    """``gym.make_vec`` with autoreset off (the evaluator resets each sub-env with its seed), async workers spawned.

    ``wrappers`` wrap each sub-env (e.g. a ``LatentActionSpace``), as ``gym.make_vec``'s. ``video_size``:
    wrap each one last in :class:`~latent_gym.evaluation.video.RenderVideoFrames` of that size (to film it).
    """
    import latent_gym  # noqa: F401  (registers the latent_gym ids)
    from latent_gym.envs.registration import check_env_kwargs, named_kwarg_errors
    from latent_gym.envs.rendering import fork_safe_vector_kwargs

    if vectorization_mode not in VECTORIZATION_MODES:
        raise ValueError(f"vectorization_mode must be one of {VECTORIZATION_MODES}, got {vectorization_mode!r}")
    check_int("num_envs", num_envs, minimum=1)
    vector_kwargs: dict[str, Any] = {"autoreset_mode": AutoresetMode.DISABLED}
    if vectorization_mode == "async":
        vector_kwargs = fork_safe_vector_kwargs(vector_kwargs)
    env_kwargs = dict(env_kwargs or {})
    check_env_kwargs(env_id, env_kwargs)
    wrappers = list(wrappers or [])
    if video_size is not None:
        from functools import partial

        from latent_gym.evaluation.video import RenderVideoFrames

        wrappers.append(partial(RenderVideoFrames, size=check_video_size(video_size)))
    with named_kwarg_errors(env_id, env_kwargs):  # async vector envs make their first sub-env here too
        return gym.make_vec(
            env_id,
            num_envs=num_envs,
            vectorization_mode=vectorization_mode,
            vector_kwargs=vector_kwargs,
            wrappers=wrappers or None,
            **env_kwargs,
        )


def _env_kwargs(agent: Any, task: EvalTask, env_kwargs: Mapping[str, Any] | None, videos: bool) -> dict[str, Any]:
    needed = getattr(agent, "env_kwargs", None)
    kwargs = {**(dict(needed()) if callable(needed) else {}), **task.kwargs, **dict(env_kwargs or {})}
    if videos:
        kwargs.setdefault("render_mode", "rgb_array")  # used only if the observations have no pixels
    return kwargs


def _check_agent(agent: Any) -> None:
    if not callable(getattr(agent, "predict", None)):
        raise TypeError(
            f"the agent must have stable-baselines3's predict(obs, state, episode_start, deterministic); {agent!r} has none"
        )


def _check_action_size(agent: Any, envs, env_id: str) -> None:
    """An agent that declares ``action_dim`` must match the env's 1-D Box action space."""
    action_dim = getattr(agent, "action_dim", None)
    space = envs.single_action_space
    if is_int(action_dim) and getattr(space, "shape", None) and tuple(space.shape) != (action_dim,):
        raise ValueError(
            f"the agent outputs {action_dim}-dim actions but {env_id}'s action space is {space}: "
            "evaluate it on a task of the robot it was trained for"
        )


def _task_shard(task: EvalTask, shard: Shard | None) -> EvalShard | None:
    """The part of ``task``'s seeds ``shard`` runs (None: the whole list, also for shard 0/1)."""
    return None if shard is None or shard.count == 1 else EvalShard(shard, task.seeds)


@dataclass(frozen=True)
class _Run:
    """How every task of one evaluation runs (the arguments of :func:`evaluate` and :func:`evaluate_many`)."""

    num_envs: int
    vectorization_mode: str
    env_kwargs: Mapping[str, Any] | None
    video_episodes: int
    video_size: int
    show_progress: bool
    wrappers: Wrappers | None
    agent_info: Mapping[str, Any] | None
    shard: Shard | None


def _evaluate_tasks(
    agent: Any, tasks: list[EvalTask], run: _Run, out: str | Path | None, suite: str | None, task_folders: bool
) -> MultiEvalResult:
    """Evaluate each task in turn, its files to ``out/<task folder>/`` (or ``out`` itself for one task without task folders)."""
    _check_agent(agent)
    from latent_gym.envs.registration import check_env_kwargs

    check_video_size(run.video_size)
    for task in tasks:  # every task's kwarg names and shard, before the first task's files are written
        check_env_kwargs(task.env_id, _env_kwargs(agent, task, run.env_kwargs, run.video_episodes > 0))
        _task_shard(task, run.shard)
    results = []
    for task, task_id in zip(tasks, lerobot_task_ids([task.env_id for task in tasks])):
        task_out = out if out is None or not task_folders else Path(out) / task_folder(task.env_id, task.label)
        results.append(_evaluate_task(agent, task, task_id, run, task_out))
    multi = MultiEvalResult(tuple(results), suite=suite, task_folders=task_folders)
    if out is not None and task_folders:
        multi.write_overall(out)
    return multi


def _evaluate_task(agent: Any, task: EvalTask, task_id: int, run: _Run, out: str | Path | None) -> EvalResult:
    from tqdm import tqdm

    from latent_gym.evaluation.video import EpisodeVideos

    num_envs, vectorization_mode, env_kwargs = run.num_envs, run.vectorization_mode, run.env_kwargs
    video_episodes, video_size, wrappers = run.video_episodes, run.video_size, run.wrappers

    check_int("video_episodes", video_episodes, minimum=0)
    if video_episodes and out is None:
        raise ValueError(f"video_episodes={video_episodes} needs an output folder (out=...)")
    check_video_size(video_size)
    kwargs = _env_kwargs(agent, task, env_kwargs, video_episodes > 0)
    task_shard = _task_shard(task, run.shard)
    seeds = task.seeds if task_shard is None else task_shard.seeds
    numbers = range(len(seeds)) if task_shard is None else task_shard.positions  # each episode's index in the whole list
    num_envs = min(num_envs, len(seeds))  # a sub-env beyond the episode count would run nothing
    # Unfilmed evaluations get no video wrapper: they pay nothing for videos.
    envs = make_eval_envs(task.env_id, num_envs, vectorization_mode, kwargs, wrappers, video_size if video_episodes else None)
    videos = None
    try:
        _check_action_size(agent, envs, task.env_id)
        if video_episodes:
            title = task.env_id if task.label == "default" else f"{task.env_id} ({task.label})"
            videos = EpisodeVideos(envs, Path(out) / "videos", video_episodes, title=title, numbers=numbers)
        reset = getattr(agent, "reset", None)
        if callable(reset):
            reset()
        with tqdm(total=len(seeds), desc=task.name, unit="episode", disable=not run.show_progress, file=sys.stderr) as bar:
            done = {"episodes": 0, "successes": 0}

            def on_episode(episode) -> None:
                done["episodes"] += 1
                done["successes"] += episode.success
                bar.update()
                bar.set_postfix(success=f"{100 * done['successes'] / done['episodes']:.0f}%")

            episodes, eval_s = run_episodes(agent, envs, seeds, videos=videos, on_episode=on_episode)
        sheet = videos.write_contact_sheet() if videos is not None else None
    finally:
        if videos is not None:
            videos.close()
        envs.close()
    result = EvalResult(
        env_id=task.env_id,
        env_kwargs=kwargs,
        episodes=tuple(replace(episode, episode_ix=numbers[episode.episode_ix]) for episode in episodes),
        eval_s=eval_s,
        agent={**agent_description(agent), **dict(run.agent_info or {})},
        label=task.label,
        num_envs=num_envs,
        vectorization_mode=vectorization_mode,
        video_paths=tuple(str(path) for path in videos.paths) if videos is not None else (),
        contact_sheet=str(sheet) if sheet is not None else None,
        task_id=task_id,
        shard=task_shard,
    )
    if out is not None:
        result.write(out)
    return result


def evaluate(
    agent: Agent,
    env_id: str,
    episodes: int = EPISODES_PER_TASK,
    num_envs: int = 4,
    vectorization_mode: str = "async",
    env_kwargs: Mapping[str, Any] | None = None,
    video_episodes: int = 0,
    out: str | Path | None = None,
    show_progress: bool = True,
    seed_start: int = EVAL_SEED_START,
    *,
    video_size: int = DEFAULT_VIDEO_SIZE,
    seeds: Sequence[int] | None = None,
    wrappers: Wrappers | None = None,
    agent_info: Mapping[str, Any] | None = None,
    shard: Shard | None = None,
) -> EvalResult:
    """Evaluate ``agent`` on ``episodes`` episodes of ``env_id``: episode ``i`` is reset with seed ``seed_start + i``.

    Args:
        agent: anything with stable-baselines3's ``predict`` (see :class:`~latent_gym.evaluation.Agent`),
            called on observations batched over the sub-envs.
        env_id: registered Gymnasium id.
        episodes: episodes to run (each seed exactly once).
        num_envs: sub-envs stepped together (at most ``episodes`` are made).
        vectorization_mode: ``"async"`` (one spawned process per sub-env) or ``"sync"``.
        env_kwargs: ``gym.make`` kwargs; they override ``agent.env_kwargs()``.
        video_episodes: film the first this many episodes as MP4 under ``out/videos``, with ``contact_sheet.png``.
        out: folder for ``eval_info.json``, ``report.md`` and the videos (nothing written if None).
        show_progress: a tqdm bar over episodes (on stderr).
        seed_start: first seed (:data:`~latent_gym.suites.EVAL_SEED_START` by default, like every suite).
        video_size: height of the videos' frames in pixels (each camera's view is ``video_size`` square),
            rendered apart from the observations, which keep their size.
        seeds: explicit reset seeds instead of ``episodes`` and ``seed_start``.
        wrappers: wrappers applied to each sub-env (``gym.make_vec``'s ``wrappers``).
        agent_info: extra entries for the result's ``agent`` description (e.g. the policy folder).
        shard: run only this part of the seeds (:class:`latent_gym.data.Shard`; seed index ``k`` goes to
            shard ``k mod N``); the result records the whole list, ``video_episodes`` counts in it.
    """
    task = EvalTask(env_id, {}, tuple(seeds) if seeds is not None else eval_seeds(episodes, seed_start))
    run = _Run(num_envs, vectorization_mode, env_kwargs, video_episodes, video_size, show_progress, wrappers, agent_info, shard)
    return _evaluate_tasks(agent, [task], run, out, suite=None, task_folders=False).results[0]


def evaluate_many(
    agent: Agent,
    tasks: str | Suite | Sequence[str | SuiteEntry | EvalTask],
    episodes: int | None = None,
    num_envs: int = 4,
    vectorization_mode: str = "async",
    env_kwargs: Mapping[str, Any] | None = None,
    video_episodes: int = 0,
    out: str | Path | None = None,
    show_progress: bool = True,
    seed_start: int = EVAL_SEED_START,
    *,
    video_size: int = DEFAULT_VIDEO_SIZE,
    wrappers: Wrappers | None = None,
    agent_info: Mapping[str, Any] | None = None,
    shard: Shard | None = None,
) -> MultiEvalResult:
    """Evaluate ``agent`` on every task of a suite (its name or :class:`~latent_gym.suites.Suite`) or a list.

    A suite entry runs its own seeds (the first ``episodes`` of them when given) with its kwargs;
    an env id runs ``episodes`` (default 50) seeds from ``seed_start``. Each task's files go to
    ``out/<task folder>/`` as it finishes (:func:`~latent_gym.evaluation.results.task_folder`), the
    overall ``eval_info.json`` (``per_task``, ``per_group``, ``overall``) and ``report.md`` to ``out``.
    ``shard`` runs that part of every task's seeds. Other arguments as :func:`evaluate`.
    """
    suite = tasks if isinstance(tasks, str) else None  # a suite's name
    if isinstance(tasks, Suite):
        suite = tasks.name
    run = _Run(num_envs, vectorization_mode, env_kwargs, video_episodes, video_size, show_progress, wrappers, agent_info, shard)
    return _evaluate_tasks(agent, eval_tasks(tasks, episodes, seed_start), run, out, suite=suite, task_folders=True)
