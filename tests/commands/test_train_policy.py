"""`latent-gym train-policy` then `latent-gym eval-policy` from the command line, on tiny data."""

import json

import pytest

from fakes import record_fake_episodes
from fakes.envs import ENV_ID
from latent_gym.cli import main

TINY = [
    "--policy.image-size", "16", "--policy.width", "4", "--policy.feature-dim", "16", "--policy.head-hidden", "16",
    "--policy.chunk-size", "2", "--stage.steps", "3", "--stage.batch-size", "4", "--stage.no-show-progress",
    "--pretrain.steps", "3", "--pretrain.batch-size", "4", "--pretrain.no-show-progress",
]  # fmt: skip


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return record_fake_episodes(tmp_path_factory.mktemp("demos") / "rec", range(3), image_size=16)


def test_trains_then_evaluates(tmp_path, demos, capsys):
    policy = tmp_path / "policy"
    assert main(["train-policy", "--strategy", "scratch", "--demos", str(demos), "--out", str(policy), *TINY]) == 0
    assert "scratch final stage: 3 steps done" in capsys.readouterr().out
    assert (policy / "config.json").is_file() and (policy / "training_curve.png").is_file()
    out = tmp_path / "eval"
    assert (
        main(
            [
                "eval-policy",
                "--policy",
                str(policy),
                "--env",
                ENV_ID,
                "--episodes",
                "2",
                "--num-envs",
                "1",
                "--sync",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    info = json.loads((out / "eval_info.json").read_text())
    assert [episode["seed"] for episode in info["per_episode"]] == [1_000_000, 1_000_001]


def test_bad_inputs_exit_2_with_one_line(tmp_path, demos, capsys):
    assert main(["train-policy", "--strategy", "lap", "--demos", str(demos), "--out", str(tmp_path / "p"), *TINY]) == 2
    assert "latent-gym train-policy: error: strategy 'lap' learns from latent actions" in capsys.readouterr().err
    assert main(["train-policy", "--strategy", "nope", "--demos", str(demos), "--out", str(tmp_path / "p")]) == 2
    assert "strategy must be one of" in capsys.readouterr().err
    assert (
        main(["train-policy", "--strategy", "scratch", "--demos", str(tmp_path / "missing"), "--out", str(tmp_path / "p")]) == 2
    )
    assert "no dataset at" in capsys.readouterr().err
