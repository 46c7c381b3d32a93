import json

import numpy as np
import pytest

from fakes import ENV_ID, record_fake_episodes
from latent_gym.data import CollectConfig, Shard, collect, load_episodes, merge_recordings, policies


def config(out, **overrides):
    values = dict(env_id=ENV_ID, out=str(out), episodes=6, policy="random", seed=100, image_size=32, show_progress=False)
    return CollectConfig(**{**values, **overrides})


def assert_same_episodes(first, second):
    a, b = load_episodes(first), load_episodes(second)
    assert [e["seed"] for e in a] == [e["seed"] for e in b]
    for x, y in zip(a, b):
        for key in ("pixels", "actions", "rewards", "is_success", "terminations", "truncations"):
            np.testing.assert_array_equal(x[key], y[key])


def test_episode_i_uses_seed_plus_i(tmp_path):
    result = collect(config(tmp_path / "rec"))
    assert (result.recorded, result.skipped, result.total) == (6, 0, 6)
    episodes = load_episodes(tmp_path / "rec")
    assert [e["seed"] for e in episodes] == list(range(100, 106))
    assert all(e["pixels"].shape[1:] == (32, 32, 3) for e in episodes)
    assert json.loads((tmp_path / "rec" / "collection.json").read_text())["policy"] == "random"


def test_interrupted_run_resumes_to_the_same_dataset(tmp_path, monkeypatch):
    collect(config(tmp_path / "whole"))
    calls = {"n": 0}
    original = policies.RandomPolicy.__call__

    def interrupt_mid_episode(self, obs):
        calls["n"] += 1
        if calls["n"] == 14:
            raise KeyboardInterrupt
        return original(self, obs)

    monkeypatch.setattr(policies.RandomPolicy, "__call__", interrupt_mid_episode)
    with pytest.raises(KeyboardInterrupt):
        collect(config(tmp_path / "cut"))
    kept = load_episodes(tmp_path / "cut")
    assert 0 < len(kept) < 6  # the finished episodes survive, the running one is not kept
    monkeypatch.setattr(policies.RandomPolicy, "__call__", original)
    with pytest.raises(FileExistsError, match="pass --resume"):
        collect(config(tmp_path / "cut"))
    result = collect(config(tmp_path / "cut", resume=True))
    assert (result.skipped, result.recorded) == (len(kept), 6 - len(kept))
    assert_same_episodes(tmp_path / "whole", tmp_path / "cut")


def test_resume_refuses_other_settings(tmp_path):
    collect(config(tmp_path / "rec", episodes=2))
    with pytest.raises(ValueError, match=r"other settings \(noise: 0.0 vs 0.5\)"):
        collect(config(tmp_path / "rec", episodes=2, noise=0.5, resume=True))


def test_shards_merge_to_the_single_run(tmp_path):
    collect(config(tmp_path / "single", policy="expert", noise=0.2))
    shards = [tmp_path / f"shard{i}" for i in range(3)]
    for i, shard in enumerate(shards):
        result = collect(config(shard, policy="expert", noise=0.2, shard=Shard(i, 3)))
        assert result.recorded == 2
    assert [e["seed"] for e in load_episodes(shards[1])] == [101, 104]
    assert merge_recordings(shards[::-1], tmp_path / "merged", show_progress=False) == 6
    assert_same_episodes(tmp_path / "single", tmp_path / "merged")
    merged_settings = json.loads((tmp_path / "merged" / "collection.json").read_text())
    single_settings = json.loads((tmp_path / "single" / "collection.json").read_text())
    assert {k: v for k, v in merged_settings.items() if k != "merged_from"} == single_settings


def test_merge_validates_shards(tmp_path):
    collect(config(tmp_path / "a", shard=Shard(0, 2)))
    collect(config(tmp_path / "b", shard=Shard(1, 2), noise=0.3))
    with pytest.raises(ValueError, match=r"other settings than the first: noise"):
        merge_recordings([tmp_path / "a", tmp_path / "b"], tmp_path / "out", show_progress=False)
    collect(config(tmp_path / "small", shard=Shard(1, 2), image_size=16))
    with pytest.raises(ValueError, match=r"image_size: 32 vs 16"):
        merge_recordings([tmp_path / "a", tmp_path / "small"], tmp_path / "out", show_progress=False)
    with pytest.raises(FileNotFoundError, match="shard .*nope does not exist"):
        merge_recordings([tmp_path / "a", tmp_path / "nope"], tmp_path / "out", show_progress=False)
    with pytest.raises(FileExistsError, match="not empty"):
        merge_recordings([tmp_path / "a"], tmp_path / "b", show_progress=False)


def test_merge_compares_episodes_without_settings(tmp_path):
    record_fake_episodes(tmp_path / "big", [0])
    record_fake_episodes(tmp_path / "small", [1], image_size=16)
    with pytest.raises(ValueError, match=r"incompatible shards: .* \(16, 16, 3\)"):
        merge_recordings([tmp_path / "big", tmp_path / "small"], tmp_path / "out", show_progress=False)


def test_config_errors_quote_the_value(tmp_path):
    with pytest.raises(ValueError, match="policy must be one of .* got 'smart'"):
        config(tmp_path, policy="smart")
    with pytest.raises(ValueError, match="episodes must be an int >= 1, got 0"):
        config(tmp_path, episodes=0)
    with pytest.raises(ValueError, match="shard must look like I/N"):
        Shard.parse("2of3")
    with pytest.raises(ValueError, match="0 <= I < N, got 3/3"):
        Shard.parse("3/3")
    with pytest.raises(ValueError, match="--task is only for Meta-World/MT1"):
        collect(config(tmp_path / "rec", task="pick-place-v3"))


def test_record_state_keeps_the_state_vector(tmp_path):
    collect(config(tmp_path / "rec", episodes=2, record_state=True))
    episodes = load_episodes(tmp_path / "rec")
    assert all(e["state"].shape == (len(e["pixels"]), 2) for e in episodes)
    collect(config(tmp_path / "plain", episodes=1))
    assert "state" not in load_episodes(tmp_path / "plain")[0]
