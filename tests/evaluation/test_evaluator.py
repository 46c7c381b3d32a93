from __future__ import annotations

import json

import imageio.v2 as imageio
import pytest

from fakes.agents import PRESS, TINY, ExpertAgent
from latent_gym.evaluation import EvalTask, eval_seeds, evaluate, evaluate_many


def _frames(path) -> int:
    reader = imageio.get_reader(path)
    try:
        return sum(1 for _ in reader)
    finally:
        reader.close()


def test_async_evaluation_writes_eval_info_report_and_videos(tmp_path, expert_wrappers):
    result = evaluate(
        ExpertAgent(), PRESS, episodes=3, num_envs=2, vectorization_mode="async", env_kwargs=TINY, video_episodes=2,
        out=tmp_path, show_progress=False, wrappers=expert_wrappers,
    )  # fmt: skip
    info = json.loads((tmp_path / "eval_info.json").read_text())
    (task,), extras = info["per_task"], info["latent_gym"]
    assert task["task_group"] == PRESS and task["metrics"]["successes"] == [True] * 3
    assert extras["per_task"][0]["seeds"] == list(eval_seeds(3)) and extras["per_task"][0]["env_steps_per_s"] > 0
    assert info["overall"]["pc_success"] == 100.0 and extras["agent"]["class"] == "fakes.agents.ExpertAgent"
    assert extras["per_task"][0]["env_kwargs"]["image_size"] == 16 and extras["per_task"][0]["vectorization_mode"] == "async"
    assert (tmp_path / "report.md").read_text().startswith("# Evaluation of fakes.agents.ExpertAgent")
    videos = task["metrics"]["video_paths"]
    assert (
        [p.rsplit("/", 1)[-1] for p in videos]
        == ["eval_episode_0.mp4", "eval_episode_1.mp4"]
        == [p.rsplit("/", 1)[-1] for p in info["overall"]["video_paths"]]
    )
    for episode, path in zip(result.episodes, videos):
        assert _frames(path) == episode.length + 1  # the reset frame, then one per step
        with imageio.get_reader(path) as reader:
            assert reader.get_meta_data()["size"] == (256, 256)  # the video size, not the 16 px observation
    assert extras["per_task"][0]["contact_sheet"].endswith("videos/contact_sheet.png")


def test_envs_without_pixel_observations_are_filmed_through_render(tmp_path, random_agent):
    result = evaluate(
        random_agent, PRESS, episodes=1, num_envs=1, vectorization_mode="sync", video_episodes=1, out=tmp_path,
        env_kwargs={**TINY, "obs_type": "state", "max_episode_steps": 3}, show_progress=False,
    )  # fmt: skip
    assert result.env_kwargs["render_mode"] == "rgb_array" and _frames(result.video_paths[0]) == 4


def test_env_kwargs_override_the_agents_and_suite_settings_keep_theirs(tmp_path, expert_wrappers):
    expert = ExpertAgent()  # asks for image_size 16
    tasks = [EvalTask(PRESS, {}, eval_seeds(2)), EvalTask(PRESS, {"light": 1}, eval_seeds(2), label="light=1")]
    multi = evaluate_many(
        expert, tasks, num_envs=2, vectorization_mode="sync", env_kwargs={"image_size": 20, "max_episode_steps": 12},
        out=tmp_path, show_progress=False, wrappers=expert_wrappers,
    )  # fmt: skip
    assert [r.env_kwargs["image_size"] for r in multi.results] == [20, 20] and multi.results[1].env_kwargs["light"] == 1
    assert expert.resets == 2  # once before each task
    info = json.loads((tmp_path / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 4 and info["overall"]["pc_success"] == 100.0
    assert [(t["task_group"], t["task_id"]) for t in info["per_task"]] == [(PRESS, 0), (PRESS, 1)]  # the settings of one env
    folders = [t["folder"] for t in info["latent_gym"]["per_task"]]
    assert folders == ["FrankaPressButton-v0", "FrankaPressButton-v0__light-1"]
    assert all((tmp_path / folder / "eval_info.json").is_file() for folder in folders)
    assert "| **overall** |" in (tmp_path / "report.md").read_text()


def test_bad_arguments_fail_before_any_env_is_made(random_agent):
    with pytest.raises(ValueError, match="out="):
        evaluate(random_agent, PRESS, episodes=1, video_episodes=1)
    with pytest.raises(TypeError, match="predict"):
        evaluate(object(), PRESS, episodes=1)
    with pytest.raises(ValueError, match="vectorization_mode"):
        evaluate(random_agent, PRESS, episodes=1, vectorization_mode="ray")
