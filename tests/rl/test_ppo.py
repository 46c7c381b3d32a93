"""PPO in the physical and latent action spaces: batched decoding, behaviour cloning, a tiny training run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from gymnasium import spaces

from fakes import FakeLAM
from latent_gym.decoders import DecoderConfig, LatentActionDecoder
from latent_gym.rl import (
    BCConfig,
    LatentActionVecEnv,
    PPOConfig,
    collect_latent_demos,
    make_ppo,
    make_training_env,
    pretrain_actor,
    train_ppo,
)

TASK = "latent_gym/FrankaLiftCube-v0"
TINY = PPOConfig(num_envs=2, n_steps=16, batch_size=16, n_epochs=1, net_arch=(16,), max_episode_steps=8)


def make_decoder(latent_dim: int = FakeLAM.latent_dim, condition_on_obs: bool = False) -> LatentActionDecoder:
    torch.manual_seed(0)
    config = DecoderConfig(
        latent_dim, 7, hidden_sizes=(16,), condition_on_obs=condition_on_obs, obs_image_size=16, obs_feature_dim=8
    )
    decoder = LatentActionDecoder(config)
    rng = np.random.default_rng(0)
    decoder.set_statistics(rng.normal(0.0, 0.01, (100, latent_dim)), rng.uniform(-1, 1, (100, 7)))
    return decoder.eval()


class CountingDecoder:
    """A Decoder that returns a fixed action and records the batch size of every call."""

    latent_dim, action_dim, condition_on_obs = 3, 7, False

    def __init__(self):
        self.batches: list[int] = []

    def decode(self, unit_latents, frames=None):
        self.batches.append(len(unit_latents))
        return np.full((len(unit_latents), 7), 2.0, dtype=np.float32)  # outside the box: the wrapper clips


def test_latent_vec_env_decodes_all_sub_envs_in_one_call_and_clips():
    decoder = CountingDecoder()
    envs = make_training_env(TASK, TINY, seed=0, decoder=decoder)
    try:
        assert envs.action_space == spaces.Box(-1.0, 1.0, (3,), np.float32)
        assert isinstance(envs.venv, LatentActionVecEnv)
        envs.reset()
        for _ in range(3):
            envs.step(np.zeros((2, 3), dtype=np.float32))
        assert decoder.batches == [2, 2, 2]
        physical = envs.venv._decoding.physical(np.zeros((2, 3), dtype=np.float32))
        np.testing.assert_array_equal(physical, np.ones((2, 7)))  # decoded 2.0, clipped to the physical bound
    finally:
        envs.close()


def test_latent_vec_env_refuses_a_decoder_that_reads_frames():
    with pytest.raises(ValueError, match="condition_on_obs"):
        make_training_env(TASK, TINY, seed=0, decoder=make_decoder(condition_on_obs=True))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n_steps", 0),
        ("gamma", 1.5),
        ("net_arch", ()),
        ("log_std_init", float("nan")),
        ("target_kl", -0.1),
        ("sde_sample_freq", 0),
        ("latent_box", "whitened"),
        ("basis_explained_variance", 0.0),
        ("basis_components", -1),
        ("basis_stds", 0.0),
        ("hold_steps", 0),
    ],
)
def test_ppo_config_rejects_bad_values_quoting_them(field, value):
    with pytest.raises(ValueError, match=field):
        PPOConfig(**{field: value})


def test_ppo_config_reaches_the_sb3_agent():
    import dataclasses

    config = dataclasses.replace(TINY, target_kl=0.05, ent_coef=0.01, use_sde=True, sde_sample_freq=3)
    envs = make_training_env(TASK, config, seed=0)
    try:
        model = make_ppo(envs, config, seed=0)
        assert (model.target_kl, model.ent_coef, model.n_steps) == (0.05, 0.01, config.n_steps)
        assert model.use_sde and model.sde_sample_freq == 3 and model.policy.use_sde
    finally:
        envs.close()


def test_unit_from_latent_inverts_latent_from_unit():
    decoder = make_decoder()
    unit = np.random.default_rng(1).uniform(-1, 1, (5, decoder.latent_dim)).astype(np.float32)
    latents = decoder.latent_from_unit(torch.from_numpy(unit)).numpy()
    np.testing.assert_allclose(decoder.unit_from_latent(latents), unit, atol=1e-5)
    assert decoder.unit_from_latent(latents * 1e3).max() <= 1.0  # outside the training range: clipped


def test_demos_are_idm_labelled_states_and_cloning_fits_the_actor():
    lam, decoder = FakeLAM(image_size=16), make_decoder()
    config = BCConfig(episodes=2, steps=300, batch_size=32, learning_rate=3e-3, log_std=-1.5)
    states, targets, expert_success = collect_latent_demos(TASK, lam, decoder, config, max_episode_steps=40)
    assert states.shape[1] == 25 and targets.shape == (len(states), FakeLAM.latent_dim)
    assert sum(lam.encode_batches) == len(states)  # one label per transition, episode by episode
    assert np.all(np.abs(targets) <= 1.0) and expert_success == 1.0
    envs = make_training_env(TASK, TINY, seed=0, decoder=decoder)
    try:
        model = make_ppo(envs, TINY, seed=0)
        mse = pretrain_actor(model, envs, states, targets, config)
        np.testing.assert_allclose(envs.obs_rms.mean, states.mean(0))
        constant = float(((targets - targets.mean(0)) ** 2).mean())
        assert mse < 0.5 * constant, (mse, constant)  # better than predicting the mean latent
        assert torch.allclose(model.policy.log_std.detach(), torch.full((FakeLAM.latent_dim,), -1.5))
        envs.reset()
        envs.step(np.zeros((TINY.num_envs, FakeLAM.latent_dim), np.float32))
        np.testing.assert_allclose(envs.obs_rms.mean, states.mean(0))  # fixed: PPO's rollouts do not move it
        pretrain_actor(model, envs, states, targets, dataclasses.replace(config, fixed_obs_statistics=False))
        envs.step(np.zeros((TINY.num_envs, FakeLAM.latent_dim), np.float32))
        assert not np.allclose(envs.obs_rms.mean, states.mean(0))
    finally:
        envs.close()


@pytest.mark.parametrize("space", ["physical", "latent-bc", "latent-bc-online"])
def test_train_ppo_evaluates_before_training_and_every_interval(space):
    lam, decoder = (FakeLAM(image_size=16), make_decoder()) if space != "physical" else (None, None)
    bc = BCConfig(episodes=1, steps=5)
    lines: list[str] = []
    model, _, curve, bc_info = train_ppo(TASK, space, 64, seed=0, config=TINY, lam=lam, decoder=decoder, bc=bc,
                                         eval_every=32, eval_episodes=2, log=lines.append)  # fmt: skip
    assert curve.steps == [0, 32, 64] and len(curve.successes) == 3 and curve.episodes == 2
    assert model.num_timesteps == 64 and curve.train_seconds > 0 and curve.eval_seconds > 0
    assert len(lines) >= 3 and "eval success" in lines[-1]
    assert bool(bc_info) == space.startswith("latent-bc")


def test_train_ppo_needs_a_latent_space_for_the_latent_settings():
    with pytest.raises(ValueError, match="needs a decoder"):
        train_ppo(TASK, "latent", 64, config=TINY)
    with pytest.raises(ValueError, match="pass demos=... or a LAM"):  # the cloning needs labelled states
        train_ppo(TASK, "latent-bc", 64, config=TINY, decoder=make_decoder())
    with pytest.raises(ValueError, match="space must be one of"):
        train_ppo(TASK, "joint", 64, config=TINY)


def test_online_decoder_policy_trains_a_copy_of_the_decoder_from_the_cloned_latent():
    from latent_gym.rl import DecodedActorPolicy

    decoder = make_decoder()
    before = {name: value.clone() for name, value in decoder.state_dict().items()}
    envs = make_training_env(TASK, TINY, seed=0)  # physical: the decoder is inside the actor
    try:
        model = make_ppo(envs, TINY, seed=0, online_decoder=decoder)
        policy = model.policy
        assert isinstance(policy, DecodedActorPolicy) and envs.action_space.shape == (7,)
        obs = torch.as_tensor(envs.normalize_obs(envs.reset()), dtype=torch.float32)
        with torch.no_grad():
            unit = policy.latent_mean(obs)
            expected = torch.as_tensor(decoder.decode_latent(decoder.latent_from_unit(unit).numpy()))
            np.testing.assert_allclose(policy.get_distribution(obs).distribution.mean.numpy(), expected.numpy(), atol=1e-5)
        model.learn(32)
        changed = [name for name, value in policy.latent_decoder.state_dict().items() if not torch.equal(value, before[name])]
        assert any(name.startswith("head.") for name in changed), "PPO trained the decoder's weights"
        assert all(torch.equal(value, before[name]) for name, value in decoder.state_dict().items()), (
            "the given decoder is untouched"
        )
    finally:
        envs.close()


def test_binary_gripper_reaches_the_training_and_evaluation_envs():
    import dataclasses

    envs = make_training_env(TASK, dataclasses.replace(TINY, binary_gripper=True), seed=0)
    try:
        assert all(env.unwrapped.control_config.binary_gripper for env in envs.venv.envs)
    finally:
        envs.close()
    assert "control" not in dataclasses.replace(TINY, binary_gripper=False).env_kwargs()


class Interrupted(Exception):
    pass


def stop_at_64(line: str) -> None:
    """A training log that interrupts the run when it reports the evaluation at 64 steps."""
    if "64 steps: eval" in line:
        raise Interrupted


def test_train_ppo_resumes_an_interrupted_run_from_its_last_evaluation(tmp_path):
    import json

    with pytest.raises(Interrupted):
        train_ppo(TASK, "physical", 96, config=TINY, eval_every=32, eval_episodes=2, log=stop_at_64, checkpoint_dir=tmp_path)
    saved = json.loads((tmp_path / "progress.json").read_text())
    assert saved["num_timesteps"] == saved["env_steps"] == 32 and saved["curve"]["steps"] == [0, 32]
    # A run saved before a config field existed resumes under a config that keeps its behaviour.
    for field in ("use_sde", "sde_sample_freq", "latent_box", "basis_stds", "hold_steps"):
        del saved["identity"]["config"][field]
    del saved["env_steps"]  # saved before hold_steps: one env step per decision
    (tmp_path / "progress.json").write_text(json.dumps(saved))
    without_cost = json.loads(json.dumps(saved))
    del without_cost["identity"]["config"]["translation_cost"]  # such a run had none; TINY's default charges 0.05
    lines: list[str] = []
    model, _, curve, _ = train_ppo(TASK, "physical", 96, config=TINY, eval_every=32, eval_episodes=2,
                                   log=lines.append, checkpoint_dir=tmp_path)  # fmt: skip
    assert any("resumed" in line and "32" in line for line in lines)
    assert model.num_timesteps == 96 and curve.steps == [0, 32, 64, 96]
    assert json.loads((tmp_path / "progress.json").read_text())["num_timesteps"] == 96
    lines.clear()
    _, _, curve, _ = train_ppo(TASK, "physical", 64, config=TINY, eval_every=32, eval_episodes=2,
                               log=lines.append, checkpoint_dir=tmp_path)  # fmt: skip
    assert any("other settings" in line for line in lines) and curve.steps == [0, 32, 64]
    (tmp_path / "progress.json").write_text(json.dumps(without_cost))
    lines.clear()
    train_ppo(TASK, "physical", 64, config=TINY, eval_every=32, eval_episodes=2, log=lines.append, checkpoint_dir=tmp_path)
    assert any("other settings" in line for line in lines)


def test_a_stop_signal_after_cloning_saves_the_run_and_the_rerun_goes_on_without_cloning_again(tmp_path, monkeypatch):
    import json
    import os
    import signal

    from latent_gym.rl import bc as bc_module
    from latent_gym.stops import Stopped

    lam, decoder, bc = FakeLAM(image_size=16), make_decoder(), BCConfig(episodes=1, steps=5)

    def signal_at_32(line: str) -> None:
        if "32 steps: eval" in line:
            os.kill(os.getpid(), signal.SIGTERM)  # a flag while PPO trains: it stops at the next env step

    def run(log):
        return train_ppo(TASK, "latent-bc", 96, config=TINY, lam=lam, decoder=decoder, bc=bc, eval_every=32,
                         eval_episodes=1, log=log, checkpoint_dir=tmp_path)  # fmt: skip

    with pytest.raises(Stopped, match=r"PPO \(latent-bc\) at 32 of 96 steps stopped by SIGTERM"):
        run(signal_at_32)
    saved = json.loads((tmp_path / "progress.json").read_text())
    assert saved["num_timesteps"] == 32 and saved["curve"]["steps"] == [0, 32] and saved["bc"]["pairs"] > 0

    def no_cloning(*args, **kwargs):
        raise AssertionError("a resumed run clones again")

    monkeypatch.setattr(bc_module, "pretrain_actor", no_cloning)
    model, _, curve, bc_info = run(lambda line: None)
    assert model.num_timesteps == 96 and curve.steps == [0, 32, 64, 96] and bc_info == saved["bc"]


def test_translation_cost_charges_the_training_reward_for_the_commanded_translation():
    import dataclasses

    plain = make_training_env(TASK, dataclasses.replace(TINY, translation_cost=0.0), seed=0)
    charged = make_training_env(TASK, dataclasses.replace(TINY, translation_cost=0.1), seed=0)
    try:
        action = np.zeros((TINY.num_envs, 7), np.float32)
        action[:, 2], action[:, 0] = -1.0, 0.5
        rewards = []
        for envs in (plain, charged):
            envs.reset()
            envs.step(action)
            rewards.append(envs.get_original_reward())  # before VecNormalize's scaling
        assert np.allclose(rewards[0] - rewards[1], 0.1 * (1.0 + 0.25))
    finally:
        plain.close()
        charged.close()


def test_critic_warmup_keeps_the_cloned_actor_while_the_critic_learns(monkeypatch):
    import copy

    from latent_gym.rl import bc as bc_module

    cloned = []

    def pretrain_and_keep(model, *args):
        mse = pretrain_actor(model, *args)
        cloned.append(copy.deepcopy(model.policy))  # the agent as cloned, before any PPO update
        return mse

    monkeypatch.setattr(bc_module, "pretrain_actor", pretrain_and_keep)
    lam, decoder = FakeLAM(image_size=16), make_decoder()

    def run(warmup: int):
        bc = BCConfig(episodes=1, steps=5, critic_warmup=warmup)
        return train_ppo(TASK, "latent-bc", 64, config=TINY, lam=lam, decoder=decoder, bc=bc, eval_every=64,
                         eval_episodes=1, log=lambda line: None)[0].policy  # fmt: skip

    warm, plain = run(64), run(0)

    def same(a, b) -> list[bool]:
        return [torch.equal(x, y) for x, y in zip(a, b, strict=True)]

    assert all(same(bc_module.actor_parameters(warm), bc_module.actor_parameters(cloned[0])))
    assert not all(same(warm.value_net.parameters(), cloned[0].value_net.parameters()))  # the critic learned
    assert not all(same(bc_module.actor_parameters(plain), bc_module.actor_parameters(cloned[1])))
    with pytest.raises(ValueError, match="critic_warmup"):
        BCConfig(critic_warmup=-1)


def test_regularization_keeps_the_actor_nearer_the_demonstrations_and_resumes_with_them(tmp_path, monkeypatch):
    from latent_gym.rl import bc as bc_module

    lam, decoder = FakeLAM(image_size=16), make_decoder()
    demos = collect_latent_demos(TASK, lam, decoder, BCConfig(episodes=1), max_episode_steps=TINY.max_episode_steps)

    def demo_mse(steps: int, checkpoint_dir=None, log=lambda line: None) -> float:
        bc = BCConfig(episodes=1, steps=5, learning_rate=3e-3, regularization_steps=steps, regularization_timesteps=10_000)
        model, envs, _, _ = train_ppo(TASK, "latent-bc", 96, config=TINY, lam=lam, decoder=decoder, bc=bc, eval_every=32,
                                      eval_episodes=1, log=log, checkpoint_dir=checkpoint_dir)  # fmt: skip
        return bc_module.CloneRegression(model.policy, envs, demos[0], demos[1], bc).mse()

    assert demo_mse(30) < 0.8 * demo_mse(0)

    with pytest.raises(Interrupted):
        demo_mse(30, tmp_path, stop_at_64)
    with np.load(tmp_path / "demos.npz") as saved:
        np.testing.assert_array_equal(saved["states"], demos[0])

    def no_labelling(*args, **kwargs):
        raise AssertionError("a resumed run labels its demonstrations again")

    monkeypatch.setattr(bc_module, "collect_latent_demos", no_labelling)
    lines: list[str] = []
    demo_mse(30, tmp_path, lines.append)
    assert any("resumed" in line for line in lines)


def test_regularization_rate_falls_linearly_to_zero_and_bad_steps_are_refused():
    from latent_gym.rl.bc import regularization_rate

    config = BCConfig(learning_rate=1e-3, regularization_steps=4, regularization_timesteps=1000)
    assert [regularization_rate(config, steps) for steps in (0, 500, 1000, 2000)] == pytest.approx([1e-3, 5e-4, 0, 0])
    with pytest.raises(ValueError, match="regularization_steps"):
        BCConfig(regularization_steps=-1)
    with pytest.raises(ValueError, match="regularization_timesteps"):
        BCConfig(regularization_timesteps=0)


def test_train_ppo_logs_its_evaluations_and_sb3_values_to_tensorboard(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, _, curve, _ = train_ppo(TASK, "physical", 64, seed=0, config=TINY, eval_every=32, eval_episodes=2,
                               log=lambda line: None, tracking="tensorboard", tracking_dir=tmp_path)  # fmt: skip
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    assert [(e.step, e.value) for e in events.Scalars("eval/success")] == [
        (step, successes / 2) for step, successes in zip(curve.steps, curve.successes)
    ]
    assert any(tag.startswith("sb3/train/") for tag in events.Tags()["scalars"])  # SB3's update statistics
    with pytest.raises(ValueError, match="needs a folder"):
        train_ppo(TASK, "physical", 64, config=TINY, tracking="tensorboard")


# ------------------------------------------------------------------------------ the PCA box and held actions
def test_optional_fields_stay_out_of_the_settings_at_their_old_values():
    from latent_gym.rl.ppo import OPTIONAL_FIELDS, config_settings

    assert not set(OPTIONAL_FIELDS) & set(config_settings(PPOConfig()))  # a run that uses none keeps its settings and key
    defaults = {field.name: field.default for field in dataclasses.fields(PPOConfig)}
    assert {name: defaults[name] for name in OPTIONAL_FIELDS} == OPTIONAL_FIELDS
    pca = dataclasses.replace(TINY, latent_box="pca", hold_steps=2)
    settings = config_settings(pca)
    assert (settings["latent_box"], settings["hold_steps"]) == ("pca", 2) and "basis_stds" not in settings
    assert PPOConfig.from_dict(settings) == pca


def counted_basis(latent_dim: int, components: int = 2):
    from latent_gym.decoders import fit_latent_basis

    rng = np.random.default_rng(0)
    return fit_latent_basis(np.clip(rng.normal(0, 0.3, (200, latent_dim)), -1, 1), components=components)


def test_the_pca_box_needs_a_basis_and_decodes_all_sub_envs_through_it_in_one_call():
    decoder, basis, pca = CountingDecoder(), counted_basis(3), dataclasses.replace(TINY, latent_box="pca")
    with pytest.raises(ValueError, match="needs the LatentBasis"):
        make_training_env(TASK, pca, seed=0, decoder=decoder)
    with pytest.raises(ValueError, match="a basis is for latent spaces with latent_box='pca'"):
        make_training_env(TASK, TINY, seed=0, decoder=decoder, basis=basis)
    envs = make_training_env(TASK, pca, seed=0, decoder=decoder, basis=basis)
    try:
        assert envs.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
        envs.reset()
        envs.step(np.zeros((2, 2), dtype=np.float32))
        assert decoder.batches == [2]
    finally:
        envs.close()


def test_latent_ppo_in_the_pca_box_fits_its_basis_to_the_demonstrations_and_clones_in_it(tmp_path):
    from latent_gym.decoders import load_latent_basis

    lam, decoder = FakeLAM(image_size=16), make_decoder()
    demos = collect_latent_demos(TASK, lam, decoder, BCConfig(episodes=2), max_episode_steps=TINY.max_episode_steps)
    pca = dataclasses.replace(TINY, latent_box="pca", basis_components=2)
    with pytest.raises(ValueError, match="fits its basis to annotated latents"):
        train_ppo(TASK, "latent", 32, config=pca, decoder=decoder)
    with pytest.raises(ValueError, match="for the frozen-decoder spaces"):
        train_ppo(TASK, "latent-bc-online", 32, config=pca, decoder=decoder, demos=demos)
    cloned = []
    model, envs, curve, bc_info = train_ppo(TASK, "latent-bc", 32, config=pca, decoder=decoder, demos=demos,
                                            bc=BCConfig(episodes=2, steps=200, learning_rate=3e-3), eval_every=32,
                                            eval_episodes=1, log=cloned.append, checkpoint_dir=tmp_path)  # fmt: skip
    assert envs.action_space.shape == (2,) and curve.steps == [0, 32] and bc_info["pairs"] == len(demos[0])
    basis = load_latent_basis(tmp_path / "latent_basis")
    assert basis.dimension == 2
    from latent_gym.rl.ppo import fit_basis

    np.testing.assert_allclose(basis.components.numpy(), fit_basis(pca, demos[1]).components.numpy(), atol=1e-6)
    # the clone regressed the demonstrations' actions in the box, not their unit-box latents
    targets = basis.action_from_unit(demos[1])
    assert bc_info["train_mse"] < float(np.mean((targets - targets.mean(0)) ** 2))


def test_held_actions_count_env_steps_in_the_budget_and_the_curve(tmp_path):
    import json

    held = dataclasses.replace(TINY, hold_steps=2)  # 8-step episodes: every decision is 2 env steps
    model, envs, curve, _ = train_ppo(TASK, "physical", 64, config=held, eval_every=32, eval_episodes=2,
                                      log=lambda line: None, checkpoint_dir=tmp_path)  # fmt: skip
    assert curve.steps == [0, 32, 64]
    # one rollout of 16 decisions x 2 sub-envs is the 64 env steps; the next rollout's first step ends learn()
    assert model.num_timesteps == 32 + 2
    saved = json.loads((tmp_path / "progress.json").read_text())
    assert (saved["num_timesteps"], saved["env_steps"]) == (32, 64)
    envs.close()
