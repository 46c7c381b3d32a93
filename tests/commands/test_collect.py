import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fakes import child_env
from latent_gym.data import load_episodes

FAKE_ENV = "fakes.envs:FakePixels-v0"  # gym.make imports the module, which registers the id


def command(*args):
    return [sys.executable, "-m", "latent_gym.cli", *map(str, args)], child_env()


def latent_gym(*args):
    argv, env = command(*args)
    return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)


def test_killed_run_resumes_to_the_same_dataset(tmp_path):
    args = [
        "collect",
        "--env",
        "fakes.envs:FakePixelsSlow-v0",
        "--policy",
        "random",
        "--episodes",
        6,
        "--image-size",
        32,
        "--no-progress",
    ]
    argv, env = command(*args, "--out", tmp_path / "cut")
    process = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    episodes_dir = tmp_path / "cut" / "episodes"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        if episodes_dir.is_dir() and len(list(episodes_dir.iterdir())) >= 2:
            break
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)  # no chance to clean up: only atomic writes save us
    process.wait()
    kept = len(load_episodes(tmp_path / "cut"))
    assert 2 <= kept < 6
    resumed = latent_gym(*args, "--out", tmp_path / "cut", "--resume")
    assert resumed.returncode == 0 and f"{6 - kept} episode(s), {kept} already present" in resumed.stdout, resumed.stderr
    assert latent_gym(*args, "--out", tmp_path / "whole").returncode == 0
    for a, b in zip(load_episodes(tmp_path / "whole"), load_episodes(tmp_path / "cut"), strict=True):
        assert a["seed"] == b["seed"]
        np.testing.assert_array_equal(a["pixels"], b["pixels"])
        np.testing.assert_array_equal(a["actions"], b["actions"])


def test_collect_shards_merge_and_resume(tmp_path):
    common = ["--env", FAKE_ENV, "--policy", "expert", "--noise", "0.1", "--episodes", 4, "--seed", 7, "--image-size", 32]
    single = latent_gym("collect", *common, "--out", tmp_path / "single")
    assert single.returncode == 0, single.stderr
    assert "recorded 4 episode(s)" in single.stdout and "collect" in single.stderr  # tqdm bar on stderr
    for i in range(2):
        shard = latent_gym("collect", *common, "--shard", f"{i}/2", "--out", tmp_path / f"shard{i}", "--no-progress")
        assert shard.returncode == 0, shard.stderr
    merged = latent_gym("merge", tmp_path / "shard0", tmp_path / "shard1", "--out", tmp_path / "merged")
    assert merged.returncode == 0 and "4 episode(s)" in merged.stdout, merged.stderr
    for a, b in zip(load_episodes(tmp_path / "single"), load_episodes(tmp_path / "merged")):
        assert a["seed"] == b["seed"]
        np.testing.assert_array_equal(a["pixels"], b["pixels"])
    again = latent_gym("collect", *common, "--out", tmp_path / "single", "--resume", "--no-progress")
    assert again.returncode == 0 and "recorded 0 episode(s), 4 already present" in again.stdout


def test_collect_errors_are_reported(tmp_path):
    unknown = latent_gym("collect", "--env", "NoSuchEnv-v0", "--episodes", 1, "--out", tmp_path / "u")
    assert unknown.returncode == 2 and "NoSuchEnv" in unknown.stderr
    missing = latent_gym("collect", "--env", FAKE_ENV, "--episodes", 1, "--out", tmp_path / "x", "--shard", "5")
    assert missing.returncode != 0 and "shard must look like I/N" in missing.stderr
    assert latent_gym("collect", "--env", FAKE_ENV, "--episodes", 1, "--out", tmp_path / "x", "--no-progress").returncode == 0
    again = latent_gym("collect", "--env", FAKE_ENV, "--episodes", 1, "--out", tmp_path / "x")
    assert again.returncode == 2 and "pass --resume to continue it" in again.stderr
    no_shards = latent_gym("merge", tmp_path / "nope", "--out", tmp_path / "y")
    assert no_shards.returncode == 2 and "nope does not exist" in no_shards.stderr


@pytest.mark.parametrize(
    "bad, problem",
    [
        (["--env", "latent_gym/NoSuchTask-v0"], "NoSuchTask"),
        (["--env", "no_such_module:Task-v0"], "no_such_module"),
        (["--env", "Meta-World/MT1", "--task", "no-such-task-v3"], "MT env name"),
    ],
)
def test_a_failed_collect_leaves_nothing_and_the_right_id_then_works(tmp_path, capsys, bad, problem):
    from latent_gym.cli import main

    out = tmp_path / "data"
    assert main(["collect", *bad, "--episodes", "1", "--out", str(out), "--no-progress"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("latent-gym collect: error: ") and problem in error[0]
    assert not out.exists()
    fixed = ["collect", "--env", "latent_gym/FrankaLiftCube-v0", "--episodes", "1", "--image-size", "16", "--out", str(out)]
    assert main([*fixed, "--no-progress"]) == 0
    assert (out / "collection.json").is_file() and len(load_episodes(out)) == 1


def test_a_collect_that_fails_in_its_first_episode_keeps_a_preexisting_empty_folder_empty(tmp_path, monkeypatch):
    from latent_gym.data import policies
    from latent_gym.data.collection import CollectConfig, collect

    out = tmp_path / "empty"
    out.mkdir()

    def broken_policy(*args, **kwargs):
        raise RuntimeError("policy crashed")

    monkeypatch.setattr(policies.EnvFamily, "policy", broken_policy)
    config = CollectConfig(env_id="latent_gym/FrankaLiftCube-v0", out=str(out), episodes=2, image_size=16, show_progress=False)
    with pytest.raises(RuntimeError, match="policy crashed"):
        collect(config)
    assert out.is_dir() and list(out.iterdir()) == []
