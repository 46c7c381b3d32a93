"""Policy heads, checkpoints, SB3-style acting, and the LAP policy as latent agent + decoder."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from fakes.policies import tiny_policy
from latent_gym.policies import Policy, load_policy

INSTRUCTION = "lift the red cube"


def _policy(head="action", **overrides):
    sizes = {"action_dim": 2, "latent_dim": 4 if head != "action" else 0}
    sizes.update(overrides)
    torch.manual_seed(0)
    policy = Policy(tiny_policy(head=head, instructions=(INSTRUCTION,), **sizes)).eval()
    rng = np.random.default_rng(0)
    if policy.config.latent_dim:
        policy.set_latent_statistics(rng.normal(size=(50, policy.config.latent_dim)))
    policy.set_action_statistics(rng.normal(size=(50, policy.config.action_dim)))
    return policy


def _frames(count, size=16, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (count, size, size, 3), dtype=np.uint8)


@pytest.mark.parametrize(
    "head, keys",
    [
        ("latent", {"latents"}),
        ("action", {"actions"}),
        ("latent-action", {"latents", "actions"}),
        ("joint", {"latents", "actions"}),
    ],
)
def test_each_head_layout_predicts_what_it_names(head, keys):
    policy = _policy(head)
    out = policy(torch.rand(3, 3, 16, 16), policy.tokenize([INSTRUCTION] * 3))
    assert set(out) == keys
    if "actions" in out:
        assert out["actions"].shape == (3, 3, 2)
    if "latents" in out:
        assert out["latents"].shape == (3, 4)


def test_a_vq_lam_adds_code_logits_and_a_cross_entropy():
    policy = _policy("latent", codebook_size=5)
    out = policy(torch.rand(2, 3, 16, 16), policy.tokenize([INSTRUCTION] * 2))
    assert out["code_logits"].shape == (2, 5)
    loss, stats = policy.latent_loss(out, torch.zeros(2, 4), torch.tensor([0, 3]))
    assert set(stats) == {"latent_mse", "code_ce"}
    assert loss.item() == pytest.approx((stats["latent_mse"] + stats["code_ce"]).item(), rel=1e-6)


def test_the_instruction_changes_the_features():
    policy = _policy("action")
    with torch.no_grad():
        torch.nn.init.normal_(policy.backbone.encoder.films[0].project.weight)  # FiLM starts as the identity
    images = torch.rand(1, 3, 16, 16).repeat(2, 1, 1, 1)
    out = policy(images, policy.tokenize([INSTRUCTION, "open the drawer"]))["actions"]
    assert not torch.allclose(out[0], out[1])


@pytest.mark.parametrize("backbone", ["resnet", "vit"])
def test_save_and_load_give_identical_actions(tmp_path, backbone):
    policy = _policy("latent-action", backbone=backbone)
    policy.checkpoint_extra = {"data_image_size": 16}
    policy.save(tmp_path / "policy", {"strategy": "lap", "data_image_size": 16})
    loaded = load_policy(tmp_path / "policy")
    frames = _frames(4)
    np.testing.assert_array_equal(
        policy.predict_chunks(frames, [INSTRUCTION] * 4), loaded.predict_chunks(frames, [INSTRUCTION] * 4)
    )
    assert loaded.checkpoint_extra["strategy"] == "lap"
    assert loaded.env_kwargs() == {"obs_type": "pixels", "image_size": 16}


def test_predict_has_the_sb3_signature_single_and_batched():
    policy = _policy("action", action_steps=1)
    frames = _frames(3)
    batch, state = policy.predict({"pixels": frames}, episode_start=np.ones(3, bool), deterministic=True)
    assert batch.shape == (3, 2) and state is None
    single, _ = policy.predict({"pixels": frames[1]}, episode_start=np.ones(1, bool))
    np.testing.assert_allclose(single, batch[1], atol=1e-5)


def test_open_loop_chunks_run_until_episode_start_asks_again():
    policy = _policy("action")  # chunk 3, executes all 3
    frames = _frames(1)
    chunk = policy.predict_chunks(frames, [INSTRUCTION])[0]
    first, _ = policy.predict(frames, episode_start=np.array([True]))
    second, _ = policy.predict(_frames(1, seed=5), episode_start=np.array([False]))  # still the same chunk
    restarted, _ = policy.predict(frames, episode_start=np.array([True]))
    np.testing.assert_allclose(np.stack([first[0], second[0], restarted[0]]), chunk[[0, 1, 0]], atol=1e-6)


def test_several_instructions_need_set_instructions():
    policy = Policy(tiny_policy(head="action", action_dim=2, instructions=("a", "b"))).eval()
    with pytest.raises(ValueError, match="set_instructions"):
        policy.predict(_frames(2))
    policy.set_instructions(["a", "b"])
    assert policy.predict(_frames(2))[0].shape == (2, 2)
    with pytest.raises(ValueError, match="2 instructions for 3 envs"):
        policy.predict(_frames(3))


def test_a_stage_two_model_does_not_act():
    with pytest.raises(ValueError, match="Stage II model"):
        _policy("latent").predict(_frames(1))


def test_only_lap_policies_export_a_latent_agent():
    with pytest.raises(ValueError, match="needs a LAP policy"):
        _policy("action").latent_agent()


def test_lap_policy_acts_the_same_through_the_latent_env(tmp_path, lam_dir):
    """The latent head in gym.make('latent_gym/Latent-...') with the action head as its decoder
    sends the physical actions the fused policy (a new chunk every step) sends."""
    policy = _policy("latent-action", action_dim=7, action_steps=1)
    decoder_dir = policy.action_decoder().save(tmp_path / "decoder")
    agent = policy.latent_agent()
    env = gym.make(
        "latent_gym/Latent-FrankaLiftCube-v0", lam=str(lam_dir), decoder=str(decoder_dir), obs_type="pixels", image_size=16
    )
    assert env.action_space.shape == (4,) and agent.action_dim == 4
    obs, _ = env.reset(seed=3)
    low, high = env.unwrapped.action_space.low, env.unwrapped.action_space.high
    for _ in range(5):
        latent, _ = agent.predict(obs)
        assert np.all(np.abs(latent) <= 1.0 + 1e-6)
        fused, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(latent)
        np.testing.assert_allclose(info["physical_action"], np.clip(fused, low, high), atol=1e-4)
        if terminated or truncated:
            break
    env.close()


def test_set_execution_changes_how_chunks_run_not_the_weights():
    policy = _policy("action")  # chunk 3, open-loop over the whole chunk
    frames = _frames(1)
    chunk = policy.predict_chunks(frames, [INSTRUCTION])[0]
    policy.set_execution("open-loop", action_steps=1)
    policy.predict(frames, episode_start=np.array([True]))
    second, _ = policy.predict(frames, episode_start=np.array([False]))
    np.testing.assert_allclose(second[0], chunk[0], atol=1e-6)  # a new chunk every step
    policy.set_execution("ensemble")
    assert policy.config.execution == "ensemble" and policy.config.action_steps == 1
    with pytest.raises(ValueError, match="execution must be one of"):
        policy.set_execution("closed-loop")


def test_lap_passes_gradient_through_latents_outside_the_annotated_range_unless_clamped():
    images, tokens = torch.rand(4, 3, 16, 16), None
    for clamp, flows in ((False, True), (True, False)):
        policy = _policy("latent-action", clamp_in_training=clamp).train()
        policy.latent_low.fill_(10.0), policy.latent_high.fill_(20.0)  # every prediction lies below the range
        tokens = policy.tokenize([INSTRUCTION] * 4)
        out = policy(images, tokens)
        out["actions"].sum().backward()
        gradient = policy.latent_head[0].weight.grad
        assert (gradient.abs().sum() > 0) == flows
        policy.eval()
        with torch.no_grad():  # acting always clamps: every latent is at the range's low end
            clamped = policy.action_head(policy.target_range()[0].expand(4, -1))
            np.testing.assert_allclose(policy(images, tokens)["actions"].flatten(1), clamped, atol=1e-6)


def test_the_latent_loss_per_dimension_is_the_sum_over_d_z_divided_by_d_z():
    policy = _policy("latent")
    out = {"latents": torch.randn(5, 4)}
    targets = torch.randn(5, 4)
    summed, _ = policy.latent_loss(out, targets)
    averaged, _ = policy.latent_loss(out, targets, per_dimension=True)
    assert averaged.item() == pytest.approx(summed.item() / 4)


def test_the_frame_head_predicts_the_next_frame_at_its_own_size():
    policy = _policy("frame", frame_size=6, latent_dim=0)
    out = policy(torch.rand(3, 3, 16, 16), policy.tokenize([INSTRUCTION] * 3))
    assert set(out) == {"next_frames"} and out["next_frames"].shape == (3, 3, 6, 6)
    target = torch.rand(3, 3, 6, 6)
    loss, stats = policy.frame_loss(out, target)
    assert loss.item() == pytest.approx(((out["next_frames"] - target) ** 2).mean().item()) and "frame_mse" in stats
    with pytest.raises(ValueError, match="predicts latent actions, not actions|Stage II|does not act|frame"):
        policy.predict({"pixels": _frames(1)})
