"""A PPO run writes only under its own folder: no stable-baselines3 log folder in the system temp directory."""

from __future__ import annotations

import tempfile

from latent_gym.rl import PPOConfig, make_ppo, make_training_env, train_ppo

TASK = "latent_gym/FrankaLiftCube-v0"
TINY = PPOConfig(num_envs=2, n_steps=16, batch_size=16, n_epochs=1, net_arch=(16,), max_episode_steps=8)


def test_ppo_learns_without_an_sb3_folder_in_the_temp_directory(tmp_path, monkeypatch, capsys):
    temp, run = tmp_path / "temp", tmp_path / "run"
    temp.mkdir()
    run.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    quiet = dict(config=TINY, eval_every=32, eval_episodes=1, log=lambda line: None, checkpoint_dir=run)
    train_ppo(TASK, "physical", 32, **quiet)
    train_ppo(TASK, "physical", 64, **quiet)  # resumes: a loaded model learns
    envs = make_training_env(TASK, TINY, seed=0)
    try:
        capsys.readouterr()
        make_ppo(envs, TINY, seed=0, verbose=1).learn(16)
    finally:
        envs.close()
    assert "total_timesteps" in capsys.readouterr().out  # verbose still prints SB3's table
    assert not list(temp.glob("SB3-*"))
    assert sorted(path.name for path in run.iterdir()) == ["model.zip", "progress.json", "vecnormalize.pkl"]
