from __future__ import annotations

import json
import math

import pytest

from latent_gym.evaluation import EpisodeResult, EvalResult, MultiEvalResult, read_eval, task_folder, wilson_interval

TOP_KEYS = {"per_task", "per_group", "overall", "latent_gym"}
"""lerobot-eval's eval_info.json (LeRobot 0.4-0.6, eval_policy_all), and latent_gym's one extra block."""
TASK_KEYS = {"task_group", "task_id", "metrics"}
METRICS_KEYS = {"sum_rewards", "max_rewards", "successes", "video_paths"}
GROUP_KEYS = {"avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes", "video_paths"}
OVERALL_KEYS = {"avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes", "eval_s", "eval_ep_s", "video_paths"}
LATENT_GYM_KEYS = {"suite", "agent", "shard", "merged_from", "per_task", "per_group", "overall"}


def _result(
    successes: list[bool], env_id: str = "latent_gym/FrankaLiftCube-v0", label: str = "default", task_id: int = 0
) -> EvalResult:
    episodes = tuple(
        EpisodeResult(episode_ix=i, seed=100 + i, success=s, sum_reward=float(i), max_reward=1.0, length=10, instruction="lift")
        for i, s in enumerate(successes)
    )
    return EvalResult(env_id, {"image_size": 16}, episodes, eval_s=2.0, agent={"class": "x.Agent"}, label=label, task_id=task_id)


def _suite() -> MultiEvalResult:
    press = "latent_gym/FrankaPressButton-v0"
    return MultiEvalResult(
        (_result([True, True]), _result([False, False, False, True], label="light=2", task_id=1), _result([True], press)),
        suite="s",
    )


def _pin_lerobot_keys(info: dict, groups: list[str]) -> None:
    assert set(info) == TOP_KEYS
    for task in info["per_task"]:
        assert set(task) == TASK_KEYS and set(task["metrics"]) == METRICS_KEYS
        assert isinstance(task["task_group"], str) and type(task["task_id"]) is int
    assert list(info["per_group"]) == groups and all(set(group) == GROUP_KEYS for group in info["per_group"].values())
    assert set(info["overall"]) == OVERALL_KEYS
    assert set(info["latent_gym"]) == LATENT_GYM_KEYS and len(info["latent_gym"]["per_task"]) == len(info["per_task"])


def test_wilson_interval_matches_the_formula_and_stays_in_range():
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and 0.2 < wilson_interval(0, 10)[1] < 0.35
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(10, 10)[0] > 0.65
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_one_env_writes_lerobots_eval_info_keys_exactly(tmp_path):
    result = _result([True, False, True, True])
    info = result.eval_info()
    _pin_lerobot_keys(info, ["latent_gym/FrankaLiftCube-v0"])
    (task,) = info["per_task"]
    assert task["task_group"] == "latent_gym/FrankaLiftCube-v0" and task["task_id"] == 0
    assert task["metrics"] == {
        "sum_rewards": [0.0, 1.0, 2.0, 3.0],
        "max_rewards": [1.0] * 4,
        "successes": [True, False, True, True],
        "video_paths": [],
    }
    overall = info["overall"]
    assert overall["pc_success"] == 75.0 and overall["n_episodes"] == 4 and overall["avg_sum_reward"] == 1.5
    assert overall["avg_max_reward"] == 1.0 and overall["eval_s"] == 2.0 and overall["eval_ep_s"] == 0.5
    assert info["per_group"]["latent_gym/FrankaLiftCube-v0"] == {
        "avg_sum_reward": 1.5, "avg_max_reward": 1.0, "pc_success": 75.0, "n_episodes": 4, "video_paths": [],
    }  # fmt: skip
    extras = info["latent_gym"]
    assert extras["suite"] is None and extras["agent"] == {"class": "x.Agent"} and extras["shard"] is None
    (more,) = extras["per_task"]
    assert more["seeds"] == [100, 101, 102, 103] and more["lengths"] == [10] * 4 and more["instructions"] == ["lift"] * 4
    assert more["label"] == "default" and more["folder"] is None and more["env_kwargs"] == {"image_size": 16}
    low, high = more["pc_success_ci95"]
    assert 0 <= low < 75 < high <= 100 and more["n_success"] == 3 and more["env_steps_per_s"] == 20.0
    assert extras["overall"]["pc_success_ci95"] == [low, high] and extras["overall"]["avg_task_pc_success"] == 75.0
    path = result.write(tmp_path)
    assert json.loads(path.read_text()) == info
    report = (tmp_path / "report.md").read_text()
    assert "| latent_gym/FrankaLiftCube-v0 | default | 4 | 75.0 |" in report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval_info.json", "report.md"]  # no temporaries left


def test_a_suite_writes_the_same_keys_with_a_group_per_env_and_integer_task_ids(tmp_path):
    multi = _suite()
    multi.write(tmp_path)
    info = json.loads((tmp_path / "eval_info.json").read_text())
    _pin_lerobot_keys(info, ["latent_gym/FrankaLiftCube-v0", "latent_gym/FrankaPressButton-v0"])
    assert [(t["task_group"].split("/")[1], t["task_id"]) for t in info["per_task"]] == [
        ("FrankaLiftCube-v0", 0), ("FrankaLiftCube-v0", 1), ("FrankaPressButton-v0", 0),
    ]  # fmt: skip
    lift = info["per_group"]["latent_gym/FrankaLiftCube-v0"]
    assert lift["n_episodes"] == 6 and lift["pc_success"] == pytest.approx(50.0)
    assert info["overall"]["n_episodes"] == 7 and info["overall"]["eval_s"] == 6.0
    extras = info["latent_gym"]
    assert extras["suite"] == "s" and extras["overall"]["n_tasks"] == 3
    assert extras["overall"]["avg_task_pc_success"] == pytest.approx((100 + 25 + 100) / 3)
    assert [t["folder"] for t in extras["per_task"]] == [
        "FrankaLiftCube-v0",
        "FrankaLiftCube-v0__light-2",
        "FrankaPressButton-v0",
    ]
    task_info = json.loads((tmp_path / "FrankaLiftCube-v0__light-2" / "eval_info.json").read_text())
    _pin_lerobot_keys(task_info, ["latent_gym/FrankaLiftCube-v0"])
    assert task_info["per_task"][0]["task_id"] == 1 and task_info["latent_gym"]["per_task"][0]["folder"] is None
    assert "**overall**" in (tmp_path / "report.md").read_text()


def test_task_folder_is_file_system_safe():
    assert task_folder("latent_gym/FrankaLiftCube-v0", "default") == "FrankaLiftCube-v0"
    assert task_folder("latent_gym/A-v0", "layout=2, light=2") == "A-v0__layout-2-light-2"


def test_no_nan_is_ever_written(tmp_path):
    """Rates of no episodes are undefined: null in the file (LeRobot would write NaN, which is not JSON)."""
    empty = EvalResult("x-v0", {"config": object()}, (), eval_s=0.0)
    info = empty.eval_info()
    json.dumps(info, allow_nan=False)  # raises on NaN or infinity
    assert info["overall"]["pc_success"] is None and info["overall"]["eval_ep_s"] is None
    assert info["per_group"]["x-v0"]["avg_sum_reward"] is None and info["latent_gym"]["overall"]["env_steps_per_s"] is None
    assert isinstance(info["latent_gym"]["per_task"][0]["env_kwargs"]["config"], str)
    mixed = MultiEvalResult((empty, _result([True]))).eval_info()
    json.dumps(mixed, allow_nan=False)
    assert mixed["overall"]["pc_success"] == 100.0 and mixed["latent_gym"]["overall"]["avg_task_pc_success"] is None
    empty.write(tmp_path)
    assert "NaN" not in (tmp_path / "eval_info.json").read_text()
    assert not math.isnan(wilson_interval(0, 0)[0])


def test_read_eval_gives_back_the_results_of_either_layout(tmp_path):
    single, multi = _result([True, False]), _suite()
    single.write(tmp_path / "one")
    multi.write(tmp_path / "suite")
    assert read_eval(tmp_path / "one") == MultiEvalResult((single,), task_folders=False)
    assert read_eval(tmp_path / "suite" / "eval_info.json") == multi
    # The previous layout (per_episode + aggregated per env), as cached study folders hold it.
    previous_task = {
        "env_id": single.env_id, "label": "default", "env_kwargs": {"image_size": 16}, "agent": {"class": "x.Agent"},
        "num_envs": 1, "vectorization_mode": "sync", "per_episode": [e.as_dict() for e in single.episodes],
        "aggregated": {**single.aggregated, "pc_success_ci95": list(single.aggregated["pc_success_ci95"])}, "video_paths": [],
    }  # fmt: skip
    (tmp_path / "previous").mkdir()
    (tmp_path / "previous" / "eval_info.json").write_text(json.dumps(previous_task))
    assert read_eval(tmp_path / "previous") == MultiEvalResult((single,), task_folders=False)
    previous_suite = {
        "suite": "s",
        "agent": {"class": "x.Agent"},
        "per_task": [{"task_group": r.env_id, "task_id": r.label, **previous_task, "env_id": r.env_id, "label": r.label,
                      "per_episode": [e.as_dict() for e in r.episodes], "aggregated": r.aggregated} for r in multi.results],
    }  # fmt: skip
    back = read_eval(previous_suite)
    assert [(r.env_id, r.label, r.task_id) for r in back.results] == [(r.env_id, r.label, r.task_id) for r in multi.results]
    assert [r.episodes for r in back.results] == [r.episodes for r in multi.results] and back.aggregated == multi.aggregated
    assert back.suite == "s" and back.task_folders


def test_read_eval_names_what_it_cannot_read(tmp_path):
    with pytest.raises(FileNotFoundError, match="no eval_info.json"):
        read_eval(tmp_path)
    with pytest.raises(ValueError, match="no 'latent_gym' block"):
        read_eval({"per_task": [{"task_group": "a", "task_id": 0, "metrics": {}}], "overall": {}})
    info = _result([True]).eval_info()
    del info["latent_gym"]["per_task"][0]["seeds"]
    with pytest.raises(ValueError, match="missing or malformed entry.*seeds"):
        read_eval(info)
