from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from fakes.agents import PRESS, TINY, ExpertActionInObs
from latent_gym.evaluation import eval_seeds, evaluate, make_eval_envs, run_episodes


class RecordResets(gym.Wrapper):
    """Logs (sub-env, seed) of every reset (sync vector envs only: one process)."""

    log: list[tuple[int, int | None]] = []
    count = 0

    def __init__(self, env):
        super().__init__(env)
        self.index = RecordResets.count
        RecordResets.count += 1

    def reset(self, *, seed=None, options=None):
        RecordResets.log.append((self.index, seed))
        return self.env.reset(seed=seed, options=options)


def _per_episode(result) -> list[dict]:
    return [episode.as_dict() for episode in result.episodes]


def _sync(agent, wrappers, **kwargs):
    return evaluate(agent, PRESS, vectorization_mode="sync", env_kwargs=TINY, wrappers=wrappers, show_progress=False, **kwargs)


def test_the_expert_succeeds_and_a_random_agent_fails(expert, random_agent, expert_wrappers):
    solved = _sync(expert, expert_wrappers, episodes=3, num_envs=2)
    assert solved.pc_success == 100.0 and all(e.length < TINY["max_episode_steps"] for e in solved.episodes)
    failed = _sync(random_agent, None, episodes=3, num_envs=2)
    assert failed.pc_success == 0.0 and [e.length for e in failed.episodes] == [TINY["max_episode_steps"]] * 3
    assert failed.aggregated["pc_success_ci95"][1] > 0  # the interval says three failures prove little


def test_each_seed_runs_exactly_once_with_more_sub_envs_than_episodes_left(expert):
    RecordResets.log, RecordResets.count = [], 0
    seeds = eval_seeds(4)
    envs = make_eval_envs(PRESS, 3, "sync", {**expert.env_kwargs(), "max_episode_steps": 12}, [ExpertActionInObs, RecordResets])
    try:
        episodes, _ = run_episodes(expert, envs, seeds)
    finally:
        envs.close()
    assert [e.seed for e in episodes] == list(seeds) and [e.episode_ix for e in episodes] == [0, 1, 2, 3]
    seeded = sorted(seed for _, seed in RecordResets.log if seed is not None)
    assert seeded == list(seeds)  # each seed reset once; sub-envs left without an episode are reset unseeded
    assert all(e.success for e in episodes)


def test_results_are_the_same_for_any_number_of_sub_envs_and_reruns(expert_wrappers):
    from fakes.agents import PRESS, TINY, ExpertAgent

    one = _sync(ExpertAgent(), expert_wrappers, episodes=4, num_envs=1)
    three = _sync(ExpertAgent(), expert_wrappers, episodes=4, num_envs=3)
    again = _sync(ExpertAgent(), expert_wrappers, episodes=4, num_envs=3)
    assert _per_episode(one) == _per_episode(three) == _per_episode(again)
    assert three.num_envs == 3 and _sync(ExpertAgent(), expert_wrappers, episodes=2, num_envs=8).num_envs == 2

    env = ExpertActionInObs(gym.make(PRESS, **TINY))  # episode i is what a plain loop gets from seed i
    try:
        obs, _ = env.reset(seed=one.episodes[2].seed)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(obs["expert_action"])
            total, done = total + reward, terminated or truncated
    finally:
        env.close()
    assert total == pytest.approx(one.episodes[2].sum_reward, abs=1e-12)


def test_the_agent_gets_each_sub_envs_instruction_and_episode_starts(expert, expert_wrappers):
    kwargs = {**TINY, "language": 3}  # a reworded instruction per seed
    result = evaluate(
        expert, PRESS, episodes=4, num_envs=2, vectorization_mode="sync", env_kwargs=kwargs, wrappers=expert_wrappers,
        show_progress=False,
    )  # fmt: skip
    env = gym.make(PRESS, **kwargs)
    try:
        told = [env.reset(seed=seed)[1]["instruction"] for seed in eval_seeds(4)]
    finally:
        env.close()
    assert [e.instruction for e in result.episodes] == told and len(set(told)) > 1
    assert expert.instructions[0] == told[:2]  # after the first reset
    seen = {text for call in expert.instructions for text in call}
    assert set(told) <= seen
    assert expert.resets == 1
    starts = np.array(expert.episode_starts)
    assert starts[0].all() and not starts[1].any()
    assert starts[1:].any(axis=1).sum() == len(expert.instructions) - 1  # one set_instructions per reset step


def test_run_episodes_refuses_a_vector_env_that_autoresets(expert):
    envs = gym.make_vec(PRESS, num_envs=1, vectorization_mode="sync", **TINY)
    try:
        with pytest.raises(ValueError, match="DISABLED"):
            run_episodes(expert, envs, [1])
    finally:
        envs.close()
