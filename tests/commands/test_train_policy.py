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
    assert info["latent_gym"]["per_task"][0]["seeds"] == [1_000_000, 1_000_001] and info["overall"]["n_episodes"] == 2


def test_bad_inputs_exit_2_with_one_line(tmp_path, demos, capsys):
    assert main(["train-policy", "--strategy", "lap", "--demos", str(demos), "--out", str(tmp_path / "p"), *TINY]) == 2
    assert "latent-gym train-policy: error: strategy 'lap' learns from latent actions" in capsys.readouterr().err
    assert main(["train-policy", "--strategy", "nope", "--demos", str(demos), "--out", str(tmp_path / "p")]) == 2
    assert "strategy must be one of" in capsys.readouterr().err
    assert (
        main(["train-policy", "--strategy", "scratch", "--demos", str(tmp_path / "missing"), "--out", str(tmp_path / "p")]) == 2
    )
    assert "no dataset at" in capsys.readouterr().err


def test_a_stop_in_pretraining_exits_143_with_one_line_and_trains_no_final_stage(tmp_path, demos, capsys, monkeypatch):
    import latent_gym.policies.training as training
    from fakes import tiny_config
    from fakes.signals import signal_at_call
    from latent_gym.data import AnnotateConfig, annotate
    from latent_gym.lam import build, save

    lam = save(build(tiny_config()), tmp_path / "lam")
    raw = record_fake_episodes(tmp_path / "raw", range(10, 13), strip_actions=True, image_size=16)
    videos = tmp_path / "videos"
    annotate(AnnotateConfig(lam=str(lam), data=str(raw), out=str(videos), show_progress=False))
    policy = tmp_path / "policy"
    argv = ["train-policy", "--strategy", "dap", "--demos", str(demos), "--videos", str(videos), "--lam", str(lam),
            "--out", str(policy), *TINY, "--pretrain.steps", "6"]  # fmt: skip
    signal_at_call(monkeypatch, training, "optimizer_step", 3)
    assert main(argv) == 143
    captured = capsys.readouterr()
    assert captured.err == (
        "latent-gym train-policy: dap: pretraining at step 3 of 6 stopped by SIGTERM "
        "(its checkpoint is kept; rerun the same command to resume)\n"
    )
    assert not (policy / "config.json").exists()  # the final stage never started
    monkeypatch.undo()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "dap pretraining: 6 steps done" in out and "dap final stage: 3 steps done" in out
