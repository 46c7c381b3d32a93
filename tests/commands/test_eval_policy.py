"""`latent-gym eval-policy` end to end with a stand-in ``latent_gym.policies`` module (a random agent)."""

from __future__ import annotations

import json
import sys
import types

import pytest

from fakes.agents import PRESS, RandomAgent
from latent_gym.cli import main

TINY = '{"image_size": 16, "max_episode_steps": 4}'


@pytest.fixture
def loaded(monkeypatch, tmp_path):
    """``load_policy`` answers a RandomAgent and records the folder and device it was given."""
    calls = []
    module = types.ModuleType("latent_gym.policies")
    module.load_policy = lambda folder, device="cpu": calls.append((folder, str(device))) or RandomAgent(action_dim=7)
    monkeypatch.setitem(sys.modules, "latent_gym.policies", module)
    (tmp_path / "policy").mkdir()
    return calls


def test_evaluates_one_env_and_writes_eval_info(loaded, tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--env", PRESS, "--episodes", "3", "--out", str(out)]
    assert (
        main([*argv, "--num-envs", "4", "--sync", "--env-kwargs", TINY, "--videos", "1", "--no-progress", "--device", "cpu"]) == 0
    )
    info = json.loads((out / "eval_info.json").read_text())
    (task,), extras = info["latent_gym"]["per_task"], info["latent_gym"]
    assert task["seeds"] == [1_000_000, 1_000_001, 1_000_002] and task["num_envs"] == 3 and extras["shard"] is None
    assert extras["agent"]["policy"].endswith("policy") and extras["agent"]["device"] == "cpu"
    assert loaded == [(str(tmp_path / "policy"), "cpu")]
    assert (
        len(info["overall"]["video_paths"]) == 1
        and "| latent_gym/FrankaPressButton-v0 | default | 3 |" in capsys.readouterr().out
    )


@pytest.fixture(scope="module")
def tiny_policies(tmp_path_factory) -> dict[str, str]:
    """A scratch policy per robot, trained for two steps on two random 4-step episodes at 16 px."""
    from fakes.policies import tiny_policy, tiny_stage
    from latent_gym.data.collection import CollectConfig, collect
    from latent_gym.policies import TrainPolicyConfig, train_policy

    root, policies = tmp_path_factory.mktemp("policies"), {}
    for robot, env_id in (("franka", "latent_gym/FrankaLiftCube-v0"), ("aloha", "latent_gym/AlohaTransferCube-v0")):
        demos, policy = root / f"{robot}-demos", root / robot
        collect(CollectConfig(env_id, str(demos), 2, policy="random", image_size=16, max_steps=4, show_progress=False))
        stage = tiny_stage(steps=2, batch_size=4)
        train_policy(TrainPolicyConfig("scratch", str(demos), str(policy), policy=tiny_policy(), stage=stage, pretrain=stage))
        policies[env_id] = str(policy)
    return policies


@pytest.mark.parametrize("env_id", ["latent_gym/FrankaLiftCube-v0", "latent_gym/AlohaTransferCube-v0"])
def test_a_trained_policy_is_filmed_at_256_px_with_a_contact_sheet(tiny_policies, env_id, tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", tiny_policies[env_id], "--env", env_id, "--episodes", "2", "--out", str(out)]
    assert main([*argv, "--videos", "1", "--num-envs", "2", "--env-kwargs", '{"max_episode_steps": 4}', "--no-progress"]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    (task,) = info["latent_gym"]["per_task"]
    assert task["env_kwargs"]["image_size"] == 16  # the policy still sees its own 16 px frames
    with imageio.get_reader(info["per_task"][0]["metrics"]["video_paths"][0]) as reader:
        frames = [frame for frame in reader]
    assert len(frames) == task["lengths"][0] + 1 and frames[0].shape == (256, 256, 3)
    assert (out / "videos" / "contact_sheet.png").is_file()
    report = (out / "report.md").read_text()
    assert "(videos/contact_sheet.png)" in report and "(videos/eval_episode_0.mp4)" in report


def test_a_video_size_below_16_px_is_refused(capsys):
    assert main(["eval-policy", "--policy", "p", "--env", PRESS, "--out", "o", "--video-size", "8"]) == 2
    assert "video_size must be an integer >= 16 (pixels), got 8" in capsys.readouterr().err


def test_evaluates_a_suite_with_the_first_seeds_of_each_entry(loaded, tmp_path, monkeypatch):
    from latent_gym import suites
    from latent_gym.evaluation import seeds

    two = suites.Suite("franka-10", "two of its tasks", suites.get_suite("franka-10").entries[-2:], 2)
    monkeypatch.setattr(seeds, "get_suite", lambda name: two)
    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--suite", "franka-10", "--episodes", "1", "--out", str(out)]
    assert main([*argv, "--sync", "--env-kwargs", TINY, "--no-progress", "--videos", "1", "--video-size", "32"]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["latent_gym"]["suite"] == "franka-10" and info["overall"]["n_episodes"] == 2
    assert [t["task_group"] for t in info["per_task"]] == [entry.env_id for entry in two.entries]
    assert [t["task_id"] for t in info["per_task"]] == [0, 0] and list(info["per_group"]) == [e.env_id for e in two.entries]
    # Each task's videos and contact sheet sit in its folder; the overall report links the sheets.
    report = (out / "report.md").read_text()
    for task, extras in zip(info["per_task"], info["latent_gym"]["per_task"]):
        folder = extras["folder"]
        assert (out / folder / "videos" / "contact_sheet.png").is_file() and len(task["metrics"]["video_paths"]) == 1
        assert f"]({folder}/videos/contact_sheet.png)" in report


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--out", "o"], "exactly one of --env and --suite"),
        (["--env", PRESS, "--suite", "franka-10", "--out", "o"], "exactly one of --env and --suite"),
        (["--suite", "nope", "--out", "o"], "unknown suite 'nope'"),
        (["--env", PRESS, "--out", "o", "--env-kwargs", "[1]"], "JSON object"),
        (["--env", PRESS, "--out", "o", "--episodes", "0"], "episodes must be an int >= 1"),
        (["--env", PRESS, "--out", "o", "--device", "gpu"], "device must be 'cpu', 'cuda' or 'cuda:N', got 'gpu'"),
    ],
)
def test_bad_flags_exit_2_with_one_line(flags, message, capsys):
    assert main(["eval-policy", "--policy", "p", *flags]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("latent-gym eval-policy: error:") and message in error and "\n" not in error


def test_a_missing_policy_folder_is_named(tmp_path, capsys):
    assert main(["eval-policy", "--policy", str(tmp_path / "none"), "--env", PRESS, "--out", str(tmp_path)]) == 2
    assert "policy folder not found" in capsys.readouterr().err


@pytest.mark.parametrize(
    "env_kwargs, message",
    [
        ('{"no_such_kwarg": 1}', f"{PRESS} takes no env kwarg(s) ['no_such_kwarg']; it accepts: background, camera"),
        ('{"cameras": 5}', f"{PRESS} cannot be made with env kwargs {{'cameras': 5}}"),
    ],
)
@pytest.mark.parametrize("mode", [["--sync"], []])
def test_a_bad_env_kwarg_is_one_line_naming_the_env_and_nothing_is_written(env_kwargs, message, mode, loaded, tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--env", PRESS, "--out", str(out), "--no-progress", *mode]
    assert main([*argv, "--env-kwargs", env_kwargs]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("latent-gym eval-policy: error:") and message in error and "\n" not in error
    assert not out.exists()


def test_a_bad_env_kwarg_fails_a_suite_before_any_task_is_written(loaded, tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--suite", "franka-10", "--out", str(out), "--sync"]
    assert main([*argv, "--env-kwargs", '{"no_such_kwarg": 1}', "--no-progress"]) == 2
    assert "takes no env kwarg(s) ['no_such_kwarg']" in capsys.readouterr().err and not out.exists()


def test_a_gpu_that_is_not_there_is_one_line_and_nothing_is_written(loaded, tmp_path, capsys):
    import torch

    device = f"cuda:{torch.cuda.device_count()}"  # one past the last GPU; with none, any cuda device
    out = tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(tmp_path / "policy"), "--env", PRESS, "--out", str(out), "--device", device]
    assert main(argv) == 2
    error = capsys.readouterr().err.strip()
    assert (
        error.startswith(f"latent-gym eval-policy: error: device '{device}' was asked for but torch sees") and "\n" not in error
    )
    assert loaded == [] and not out.exists()
