from __future__ import annotations

import pytest

from latent_gym.evaluation import EvalTask, eval_seeds, eval_tasks
from latent_gym.suites import EVAL_SEED_START, get_suite


def test_episode_i_uses_eval_seed_start_plus_i():
    assert eval_seeds(3) == (EVAL_SEED_START, EVAL_SEED_START + 1, EVAL_SEED_START + 2)
    assert eval_seeds(2, seed_start=7) == (7, 8)


@pytest.mark.parametrize("episodes", [0, -1, True, 2.0])
def test_eval_seeds_rejects_bad_counts(episodes):
    with pytest.raises(ValueError, match="episodes"):
        eval_seeds(episodes)


def test_suite_tasks_keep_their_seeds_and_kwargs_cut_to_episodes():
    suite = get_suite("franka-10-plus")
    tasks = eval_tasks("franka-10-plus", episodes=2)
    assert len(tasks) == len(suite.entries)
    for task, entry in zip(tasks, suite.entries):
        assert (task.env_id, dict(task.kwargs), task.label) == (entry.env_id, dict(entry.kwargs), entry.label)
        assert task.seeds == entry.seeds[:2] == eval_seeds(2)  # the same numbers as an --env run


def test_env_ids_get_the_default_seed_list():
    (task,) = eval_tasks(["latent_gym/FrankaLiftCube-v0"])
    assert task.seeds == eval_seeds(50) and task.label == "default" and task.name == "FrankaLiftCube-v0"


def test_eval_task_rejects_repeated_or_missing_seeds():
    with pytest.raises(ValueError, match="repeat"):
        EvalTask("latent_gym/FrankaLiftCube-v0", {}, (1, 1))
    with pytest.raises(ValueError, match="non-empty"):
        EvalTask("latent_gym/FrankaLiftCube-v0", {}, ())
    with pytest.raises(TypeError, match="task is"):
        eval_tasks([3])
