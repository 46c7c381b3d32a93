"""``eval-policy --shard I/N`` and ``latent-gym eval-merge`` end to end, with a stand-in ``latent_gym.policies``."""

from __future__ import annotations

import json
import sys
import types

import pytest

import fakes.envs  # noqa: F401  (registers FakePixels-v0)
from fakes.agents import PixelMeanAgent
from fakes.eval_info import per_episode_view
from latent_gym.cli import main

FAKE = "fakes.envs:FakePixels-v0"


@pytest.fixture
def policy(monkeypatch, tmp_path):
    """A policy folder whose ``load_policy`` answers a PixelMeanAgent (an episode's result depends on its seed only)."""
    dims = {"action_dim": 2}
    module = types.ModuleType("latent_gym.policies")
    module.load_policy = lambda folder, device="cpu": PixelMeanAgent(dims["action_dim"], str(device))
    monkeypatch.setitem(sys.modules, "latent_gym.policies", module)
    (tmp_path / "policy").mkdir()
    return dims


def _eval(tmp_path, out, *flags) -> None:
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--out", str(tmp_path / out), "--sync", "--no-progress"]
    assert main([*argv, "--num-envs", "2", "--videos", "2", *flags]) == 0


def _info(folder) -> dict:
    return json.loads((folder / "eval_info.json").read_text())


def _one_env(tmp_path, out, *flags) -> None:
    _eval(tmp_path, out, "--env", FAKE, "--episodes", "5", "--env-kwargs", '{"image_size": 8}', *flags)


def test_two_shards_of_one_env_merge_into_the_unsharded_eval_info(policy, tmp_path, capsys):
    _one_env(tmp_path, "whole")
    _one_env(tmp_path, "s0", "--shard", "0/2")
    _one_env(tmp_path, "s1", "--shard", "1/2", "--device", "cpu")
    assert "latent-gym eval-merge SHARD_DIR... --out NEW_FOLDER" in capsys.readouterr().out
    shard = _info(tmp_path / "s1")["latent_gym"]
    assert shard["shard"] == {"index": 1, "count": 2} and shard["per_task"][0]["seeds"] == [1_000_001, 1_000_003]
    assert shard["per_task"][0]["all_seeds"] == list(range(1_000_000, 1_000_005))
    assert main(["eval-merge", str(tmp_path / "s1"), str(tmp_path / "s0"), "--out", str(tmp_path / "merged")]) == 0
    assert "merged 2 shards" in capsys.readouterr().out
    merged, whole = _info(tmp_path / "merged"), _info(tmp_path / "whole")
    assert merged["per_task"][0]["metrics"]["successes"] == whole["per_task"][0]["metrics"]["successes"]
    assert per_episode_view(merged) == per_episode_view(whole)
    assert sorted(p.name for p in (tmp_path / "merged" / "videos").iterdir()) == ["eval_episode_0.mp4", "eval_episode_1.mp4"]
    assert (tmp_path / "merged" / "report.md").read_text() == (tmp_path / "whole" / "report.md").read_text().replace(
        "![contact sheet](videos/contact_sheet.png)\n\n", ""
    ).replace(
        _row(whole), _row(merged)
    )  # fmt: skip


def _row(info: dict) -> str:
    """The summary row's env steps/s (the merge's is the shards' steps over their summed seconds)."""
    return f"| {info['latent_gym']['per_task'][0]['env_steps_per_s']:.1f} |"


def test_two_shards_of_a_suite_merge_into_the_unsharded_eval_info(policy, tmp_path, monkeypatch):
    from latent_gym import suites
    from latent_gym.evaluation import seeds

    policy["action_dim"] = 7
    two = suites.Suite("franka-10", "two of its tasks", suites.get_suite("franka-10").entries[-2:], 2)
    monkeypatch.setattr(seeds, "get_suite", lambda name: two)
    flags = ["--suite", "franka-10", "--episodes", "3", "--env-kwargs", '{"image_size": 16, "max_episode_steps": 3}']
    _eval(tmp_path, "whole", *flags)
    _eval(tmp_path, "s0", *flags, "--shard", "0/2")
    _eval(tmp_path, "s1", *flags, "--shard", "1/2")
    assert main(["eval-merge", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(tmp_path / "merged")]) == 0
    merged, whole = _info(tmp_path / "merged"), _info(tmp_path / "whole")
    assert per_episode_view(merged) == per_episode_view(whole) and merged["latent_gym"]["suite"] == "franka-10"
    for task in whole["latent_gym"]["per_task"]:
        assert per_episode_view(_info(tmp_path / "merged" / task["folder"])) == per_episode_view(
            _info(tmp_path / "whole" / task["folder"])
        )


@pytest.mark.parametrize(
    ("shards", "message"),
    [
        (["s0", "s0"], "s0 are both shard 0/2: their episodes overlap"),
        (["s0"], "shard(s) 1/2 missing: pass the folders of all 2 shards"),
        (["s0", "other1"], "is not a shard of the evaluation in"),
        (["s0", "whole"], "whole is not a shard: it evaluated every seed"),
        (["s0", "s1-of-3"], "shard count: 2 vs 3"),
        (["s0", "nowhere"], "shard folder"),
    ],
)
def test_bad_shard_sets_are_refused_with_one_line_and_nothing_written(policy, tmp_path, capsys, shards, message):
    kwargs = '{"image_size": 8}'
    _one_env(tmp_path, "s0", "--shard", "0/2")
    _one_env(tmp_path, "whole")
    _eval(
        tmp_path,
        "other1",
        "--env",
        FAKE,
        "--episodes",
        "5",
        "--env-kwargs",
        '{"image_size": 8, "max_length": 4}',
        "--shard",
        "1/2",
    )
    _eval(tmp_path, "s1-of-3", "--env", FAKE, "--episodes", "5", "--env-kwargs", kwargs, "--shard", "1/3")
    capsys.readouterr()
    out = tmp_path / "merged"
    assert main(["eval-merge", *(str(tmp_path / name) for name in shards), "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("latent-gym eval-merge: error:") and message in error and "\n" not in error
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_settings_that_differ_are_named(policy, tmp_path, capsys):
    _one_env(tmp_path, "s0", "--shard", "0/2")
    _eval(
        tmp_path, "s1", "--env", FAKE, "--episodes", "5", "--env-kwargs", '{"image_size": 8, "max_length": 4}', "--shard", "1/2"
    )
    assert main(["eval-merge", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(tmp_path / "m")]) == 2
    assert (
        "env_kwargs: {'image_size': 8, 'render_mode': 'rgb_array'} vs {'image_size': 8, 'max_length': 4"
        in capsys.readouterr().err
    )
    _one_env(tmp_path, "s1-seeds", "--shard", "1/2", "--seed-start", "7")
    assert main(["eval-merge", str(tmp_path / "s0"), str(tmp_path / "s1-seeds"), "--out", str(tmp_path / "m")]) == 2
    assert "seed list: [1000000, 1000001" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_an_existing_output_is_not_touched(policy, tmp_path, capsys):
    _one_env(tmp_path, "s0", "--shard", "0/2")
    _one_env(tmp_path, "s1", "--shard", "1/2")
    (tmp_path / "merged").mkdir()
    (tmp_path / "merged" / "keep.txt").write_text("mine")
    assert main(["eval-merge", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(tmp_path / "merged")]) == 2
    assert "already exists and is not an empty folder" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "merged").iterdir()] == ["keep.txt"]
    assert main(["eval-merge", "--out", str(tmp_path / "m")]) == 2
