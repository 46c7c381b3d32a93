from __future__ import annotations

import json
import math

import pytest

from latent_gym.evaluation import EpisodeResult, EvalResult, MultiEvalResult, task_folder, wilson_interval


def _result(successes: list[bool], env_id: str = "latent_gym/FrankaLiftCube-v0", label: str = "default") -> EvalResult:
    episodes = tuple(
        EpisodeResult(episode_ix=i, seed=100 + i, success=s, sum_reward=float(i), max_reward=1.0, length=10)
        for i, s in enumerate(successes)
    )
    return EvalResult(env_id, {"image_size": 16}, episodes, eval_s=2.0, agent={"class": "x.Agent"}, label=label)


def test_wilson_interval_matches_the_formula_and_stays_in_range():
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and 0.2 < wilson_interval(0, 10)[1] < 0.35
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(10, 10)[0] > 0.65
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_eval_info_has_lerobots_shape(tmp_path):
    result = _result([True, False, True, True])
    info = result.eval_info()
    assert set(info) >= {"per_episode", "aggregated", "video_paths", "env_id", "env_kwargs", "agent"}
    assert set(info["per_episode"][0]) >= {"episode_ix", "seed", "success", "sum_reward", "max_reward", "length"}
    aggregated = info["aggregated"]
    assert aggregated["pc_success"] == 75.0 and aggregated["n_episodes"] == 4
    low, high = aggregated["pc_success_ci95"]
    assert 0 <= low < 75 < high <= 100
    assert aggregated["avg_sum_reward"] == 1.5 and aggregated["avg_max_reward"] == 1.0
    assert aggregated["eval_s"] == 2.0 and aggregated["eval_ep_s"] == 0.5 and aggregated["env_steps_per_s"] == 20.0
    path = result.write(tmp_path)
    assert json.loads(path.read_text()) == info
    report = (tmp_path / "report.md").read_text()
    assert "| latent_gym/FrankaLiftCube-v0 | default | 4 | 75.0 |" in report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval_info.json", "report.md"]  # no temporaries left


def test_multi_result_pools_episodes_and_writes_a_folder_per_task(tmp_path):
    multi = MultiEvalResult((_result([True, True]), _result([False, False, False, True], label="light=2")), suite="s")
    overall = multi.aggregated
    assert overall["n_episodes"] == 6 and overall["pc_success"] == pytest.approx(50.0)
    assert overall["avg_task_pc_success"] == pytest.approx(62.5) and overall["n_tasks"] == 2
    multi.write(tmp_path)
    info = json.loads((tmp_path / "eval_info.json").read_text())
    assert [t["task_id"] for t in info["per_task"]] == ["default", "light=2"]
    assert (tmp_path / "FrankaLiftCube-v0__light-2" / "eval_info.json").is_file()
    assert "**overall**" in (tmp_path / "report.md").read_text()


def test_task_folder_is_file_system_safe():
    assert task_folder("latent_gym/FrankaLiftCube-v0", "default") == "FrankaLiftCube-v0"
    assert task_folder("latent_gym/A-v0", "layout=2, light=2") == "A-v0__layout-2-light-2"


def test_nan_is_written_as_null():
    result = EvalResult("x-v0", {"config": object()}, (), eval_s=0.0)
    info = result.eval_info()
    assert info["aggregated"]["pc_success"] is None and isinstance(info["env_kwargs"]["config"], str)
    assert not math.isnan(wilson_interval(0, 0)[0])
