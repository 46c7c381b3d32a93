"""The stage kinds of the demo's pipeline and the RL benchmark, run by the study's cache."""

import dataclasses

import pytest

from latent_gym.rl.ppo import PPOConfig
from latent_gym.stops import Stopped
from latent_gym.study.cache import execute, log_path, read_record
from latent_gym.study.pipeline_stages import checkpoint_dir, given_checkpoint
from latent_gym.study.plan import StageGraph
from latent_gym.study.spec import STAGE_KINDS
from latent_gym.study.stages import STAGE_FUNCTIONS

TASK = "latent_gym/FrankaLiftCube-v0"
TINY = PPOConfig(num_envs=2, n_steps=16, batch_size=16, n_epochs=1, net_arch=(16,), max_episode_steps=8)
KINDS = ("decoder", "loop_score", "bc_demos", "ppo", "rl_throughput")


def test_every_pipeline_kind_has_a_function_and_takes_resources():
    assert set(KINDS) <= set(STAGE_FUNCTIONS) and set(KINDS) <= set(STAGE_KINDS)


def test_a_stopped_ppo_stage_continues_from_its_last_evaluation(tmp_path, monkeypatch):
    import latent_gym.evaluation as evaluation
    from fakes.signals import signal_at_call

    config = {"task_id": TASK, "space": "physical", "total_timesteps": 64, "seed": 0, "ppo": dataclasses.asdict(TINY),
              "bc": None, "eval_every": 32, "eval_episodes": 2}  # fmt: skip
    graph = StageGraph()
    stage = graph.stages[graph.add("ppo", "ppo physical", config)]
    signal_at_call(monkeypatch, evaluation, "run_episodes", 2)  # SIGTERM at the evaluation after 32 steps
    with pytest.raises(Stopped, match="PPO"):
        execute(tmp_path, stage, STAGE_FUNCTIONS["ppo"], {})
    assert read_record(tmp_path, stage)["state"] == "interrupted"
    monkeypatch.undo()
    record = execute(tmp_path, stage, STAGE_FUNCTIONS["ppo"], {})
    assert record["state"] == "done" and record["attempts"] == 2
    assert record["result"]["curve"]["steps"] == [0, 32, 64]  # the saved evaluations are kept, the rest trained
    assert "resumed from" in log_path(tmp_path, stage).read_text()


def test_a_given_checkpoint_is_keyed_by_its_weights(tmp_path):
    from types import SimpleNamespace

    (tmp_path / "model.safetensors").write_bytes(b"first")
    first = given_checkpoint(tmp_path)
    (tmp_path / "model.safetensors").write_bytes(b"second")
    assert given_checkpoint(tmp_path)["path"] == first["path"] and given_checkpoint(tmp_path) != first
    context = SimpleNamespace(inputs={}, stage=SimpleNamespace(config={"given": {"decoder": first}}))
    assert checkpoint_dir(context, "decoder") == tmp_path.resolve()
