"""Subprocess smoke runs of examples/ppo_latent.py and examples/sac_latent.py with tiny budgets."""

import json
import subprocess
from pathlib import Path

import pytest

from fakes.scripts import run_script

EXAMPLES = Path(__file__).parents[2] / "examples"
TINY_PIPELINE = ["--pipeline.episodes", "2", "--pipeline.image-size", "16", "--pipeline.steps", "2",
                 "--pipeline.decoder-steps", "10", "--pipeline.no-progress"]  # fmt: skip
TINY_PPO = ["--ppo.num-envs", "2", "--ppo.n-steps", "16", "--ppo.batch-size", "16", "--ppo.max-episode-steps", "8",
            "--total-timesteps", "64", "--eval-every", "32", "--eval-episodes", "1"]  # fmt: skip
SAC_FLAGS = ["--eval-episodes", "1", "--obs-type", "state", "--image-size", "16"]


def run_example(script: str, *flags: str) -> subprocess.CompletedProcess:
    return run_script(EXAMPLES / script, *flags, timeout=300)


def check_outputs(out: Path, result: subprocess.CompletedProcess) -> dict:
    results = json.loads((out / "results.json").read_text())
    assert 0.0 <= results["final_success_rate"] <= 1.0
    assert (out / "training_curve.png").stat().st_size > 0
    assert f"final success rate over 1 episodes: {results['final_success_rate']:.2f}" in result.stdout
    return results


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """PPO from a behaviour-cloned latent policy, building the tiny pipeline first."""
    out = tmp_path_factory.mktemp("ppo")
    result = run_example("ppo_latent.py", "--space", "latent-bc", "--bc.episodes", "1", "--bc.steps", "5",
                         "--out", str(out), *TINY_PPO, *TINY_PIPELINE)  # fmt: skip
    return out, result


def test_ppo_builds_the_tiny_pipeline_clones_and_trains(ppo_run):
    out, result = ppo_run
    results = check_outputs(out, result)
    assert (out / "pipeline" / "lam" / "config.json").is_file() and (out / "pipeline" / "decoder" / "config.json").is_file()
    assert (out / "ppo_agent.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    assert results["args"]["total_timesteps"] == 64 and results["args"]["pipeline"]["episodes"] == 2
    assert results["eval_curve"]["steps"] == [0, 32, 64], "evaluated before training and every --eval-every steps"
    assert results["bc"]["pairs"] > 0 and results["train_steps_per_s"] > 0
    assert len(list((out / "pipeline" / "data" / "episodes").iterdir())) == 2, "--pipeline.episodes reached the pipeline"
    assert json.loads((out / "pipeline" / "lam" / "config.json").read_text())["config"]["image_size"] == 16


def test_ppo_in_the_physical_space_needs_no_latent_space(tmp_path):
    result = run_example("ppo_latent.py", "--space", "physical", "--out", str(tmp_path), *TINY_PPO)
    results = check_outputs(tmp_path, result)
    assert not (tmp_path / "pipeline").exists() and results["bc"] == {}


def test_ppo_rejects_an_unknown_space(tmp_path):
    result = run_script(EXAMPLES / "ppo_latent.py", "--space", "joints", "--out", str(tmp_path), timeout=120, check=False)
    assert result.returncode == 2 and "space must be one of" in result.stderr


def test_sac_trains_with_a_given_lam_and_decoder(ppo_run, tmp_path):
    pipeline = ppo_run[0] / "pipeline"
    result = run_example("sac_latent.py", *SAC_FLAGS, "--total-timesteps", "100", "--learning-starts", "40", "--batch-size", "16",
                         "--lam", str(pipeline / "lam"), "--decoder", str(pipeline / "decoder"), "--out", str(tmp_path))  # fmt: skip
    check_outputs(tmp_path, result)
    assert not (tmp_path / "pipeline").exists(), "given --lam/--decoder, no pipeline is built"
