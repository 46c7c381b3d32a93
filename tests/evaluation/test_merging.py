"""Sharded evaluation: each shard runs seed indices k with k mod N == I, and the merge is the unsharded run."""

from __future__ import annotations

import json

import pytest

import fakes.envs  # noqa: F401  (registers FakePixels-v0)
from fakes.agents import PixelMeanAgent
from fakes.eval_info import per_episode_view
from latent_gym.data import Shard
from latent_gym.evaluation import EvalTask, evaluate, evaluate_many, merge_shards

FAKE = "fakes.envs:FakePixels-v0"
KWARGS = {"image_size": 8}
TASKS = [EvalTask(FAKE, {}, (10, 11, 12, 13, 14)), EvalTask(FAKE, {"max_length": 4}, (20, 21, 22), label="short")]


def _suite(out, shard=None):
    return evaluate_many(
        PixelMeanAgent(), TASKS, num_envs=2, vectorization_mode="sync", env_kwargs=KWARGS, video_episodes=2, out=out,
        show_progress=False, shard=shard,
    )  # fmt: skip


def _info(folder) -> dict:
    return json.loads((folder / "eval_info.json").read_text())


def test_two_shards_merge_into_the_unsharded_suite_episode_by_episode(tmp_path):
    whole = _suite(tmp_path / "whole")
    shards = [_suite(tmp_path / f"shard{i}", Shard(i, 2)) for i in range(2)]
    # Seed index k went to shard k mod 2; each shard records which it is and the whole list.
    assert [[e.seed for e in r.episodes] for r in shards[0].results] == [[10, 12, 14], [20, 22]]
    assert [[e.episode_ix for e in r.episodes] for r in shards[1].results] == [[1, 3], [1]]
    first = _info(tmp_path / "shard1")["latent_gym"]
    assert first["shard"] == {"index": 1, "count": 2} and first["per_task"][0]["all_seeds"] == [10, 11, 12, 13, 14]
    # The shards film the episodes the unsharded run films (0 and 1 of each task), one each.
    assert [p.rsplit("/", 1)[-1] for p in shards[1].results[0].video_paths] == ["eval_episode_1.mp4"]

    merged = merge_shards([tmp_path / "shard1", tmp_path / "shard0"], tmp_path / "merged")
    assert [r.episodes for r in merged.results] == [r.episodes for r in whole.results]
    assert per_episode_view(_info(tmp_path / "merged")) == per_episode_view(_info(tmp_path / "whole"))
    for result in whole.results:  # each task's own folder too, with the videos beside it
        folder = result.env_id.split(":")[-1] + ("" if result.label == "default" else f"__{result.label}")
        assert per_episode_view(_info(tmp_path / "merged" / folder)) == per_episode_view(_info(tmp_path / "whole" / folder))
        assert sorted(p.name for p in (tmp_path / "merged" / folder / "videos").iterdir()) == [
            "eval_episode_0.mp4",
            "eval_episode_1.mp4",
        ]
    assert _info(tmp_path / "merged")["latent_gym"]["merged_from"] == [str(tmp_path / "shard1"), str(tmp_path / "shard0")]
    assert merged.results[0].eval_s == pytest.approx(sum(s.results[0].eval_s for s in shards))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_a_shard_of_one_env_and_a_shard_without_episodes(tmp_path):
    kwargs = dict(episodes=3, num_envs=1, vectorization_mode="sync", env_kwargs=KWARGS, show_progress=False)
    whole = evaluate(PixelMeanAgent(), FAKE, out=tmp_path / "whole", **kwargs)
    for i in range(3):
        evaluate(PixelMeanAgent(), FAKE, out=tmp_path / f"s{i}", shard=Shard(i, 3), **kwargs)
    merged = merge_shards([tmp_path / f"s{i}" for i in range(3)], tmp_path / "merged")
    assert not merged.task_folders and merged.results[0].episodes == whole.episodes
    assert per_episode_view(_info(tmp_path / "merged")) == per_episode_view(_info(tmp_path / "whole"))
    assert "shard 0/3" in (tmp_path / "s0" / "report.md").read_text().splitlines()[0]
    with pytest.raises(ValueError, match="shard 3/4 gets no episode of a task with 3 seed"):
        evaluate(PixelMeanAgent(), FAKE, out=tmp_path / "none", shard=Shard(3, 4), **kwargs)
    assert not (tmp_path / "none").exists()
    assert evaluate(PixelMeanAgent(), FAKE, shard=Shard(0, 1), **kwargs).shard is None  # 0/1 is the whole run
