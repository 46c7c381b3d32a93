"""Every paradigm x regularizer builds and learns; encode/predict conversions and errors."""

import numpy as np
import pytest
import torch

from fakes import SQUARE_IMAGE_SIZE as IMAGE_SIZE
from fakes import moving_square_pairs, tiny_config, to_tensor
from latent_gym.lam import LatentActionModel, build

PARADIGMS = ["lapo", "laof", "como", "cfd_ae"]
REGULARIZERS = ["ae", "vae", "vq", "sparsity", "sigreg"]  # spelled out: the registry must hold them all


def _train(model, obs, next_obs, steps=30, lr=3e-3):
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr)
    history = []
    for _ in range(steps):
        loss, stats = model.compute_loss(obs, next_obs)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        assert all(isinstance(v, torch.Tensor) and v.ndim == 0 and not v.requires_grad for v in stats.values())
        history.append({name: float(value) for name, value in stats.items()})
    return history


@pytest.mark.parametrize("regularizer", REGULARIZERS)
@pytest.mark.parametrize("paradigm", PARADIGMS)
def test_every_combination_trains(paradigm, regularizer, square_pairs):
    obs, next_obs, _ = (to_tensor(x) if x.ndim == 4 else x for x in square_pairs)
    model = build(tiny_config(paradigm=paradigm, regularizer=regularizer))
    assert isinstance(model, LatentActionModel)
    history = _train(model, obs, next_obs)
    assert all(np.isfinite(s["loss"]) for s in history)
    assert np.mean([s["method_loss"] for s in history[-3:]]) < 0.85 * np.mean([s["method_loss"] for s in history[:3]])
    assert np.mean([s["loss"] for s in history[-3:]]) < np.mean([s["loss"] for s in history[:3]])
    expected_terms = {
        "lapo": ["recon_loss"],
        "laof": ["recon_loss", "flow_loss"],
        "como": ["recon_loss"],
        "cfd_ae": ["delta_loss"],
    }[paradigm]
    assert all(key in history[-1] for key in [*expected_terms, "loss", "reg_loss", "reg_weight"])


def test_loss_is_method_plus_weighted_regularizer(square_pairs):
    obs, next_obs = to_tensor(square_pairs[0]), to_tensor(square_pairs[1])
    model = build(tiny_config(regularizer="sparsity", reg_weight=0.5)).eval()
    loss, stats = model.compute_loss(obs, next_obs)
    stats = {name: float(value) for name, value in stats.items()}
    assert float(loss.detach()) == pytest.approx(stats["method_loss"] + 0.5 * stats["reg_loss"], rel=1e-6)
    assert stats["method_loss"] == pytest.approx(stats["recon_loss"]) and stats["reg_weight"] == 0.5


def test_vq_statistics_are_reported(square_pairs):
    model = build(tiny_config(regularizer="vq"))
    _, stats = model.compute_loss(to_tensor(square_pairs[0]), to_tensor(square_pairs[1]))
    assert 0 < stats["vq/usage"] <= 1 and 1 <= stats["vq/perplexity"] <= 8


def test_lapo_latents_carry_the_motion():
    obs, next_obs, shifts = moving_square_pairs(64, seed=1, max_shift=1)
    model = build(tiny_config(regularizer="ae", latent_dim=4))
    history = _train(model, to_tensor(obs), to_tensor(next_obs), steps=60, lr=5e-3)
    assert history[-1]["recon_loss"] < 0.6 * history[0]["recon_loss"]
    z = model.encode(obs, next_obs)
    design = np.c_[z, np.ones(len(z))]
    residual = shifts - design @ np.linalg.lstsq(design, shifts, rcond=None)[0]
    assert residual.var() < 0.8 * shifts.var()  # a linear read-out of z explains the shift


def test_encode_and_predict_accept_numpy_and_torch(square_pairs):
    obs, next_obs, _ = square_pairs
    model = build(tiny_config(regularizer="vae"))
    z = model.encode(obs, next_obs)
    assert isinstance(z, np.ndarray) and z.dtype == np.float32 and z.shape == (32, 4)
    z_torch = model.encode(to_tensor(obs), to_tensor(next_obs))
    assert isinstance(z_torch, torch.Tensor)
    np.testing.assert_allclose(z, z_torch.numpy(), atol=1e-6)
    np.testing.assert_allclose(model.encode(obs, next_obs), z)  # deterministic (VAE mean)
    predicted = model.predict(obs, z)
    assert predicted.shape == (32, IMAGE_SIZE, IMAGE_SIZE, 3) and predicted.dtype == np.float32
    assert predicted.min() >= 0.0 and predicted.max() <= 1.0
    assert model.predict(to_tensor(obs), torch.from_numpy(z)).shape == (32, 3, IMAGE_SIZE, IMAGE_SIZE)
    assert model.training  # encode/predict restore the training flag


def test_batched_inference_matches_one_pair_at_a_time(square_pairs):
    obs, next_obs, _ = square_pairs
    model = build(tiny_config(regularizer="vq")).eval()
    batched = model.encode(obs[:5], next_obs[:5])
    single = np.concatenate([model.encode(obs[i : i + 1], next_obs[i : i + 1]) for i in range(5)])
    np.testing.assert_allclose(batched, single, atol=1e-5)


def test_input_errors_name_the_problem(square_pairs):
    obs, next_obs, _ = square_pairs
    model = build(tiny_config())
    with pytest.raises(ValueError, match="image size .*reads 16x16"):
        model.encode(np.zeros((2, 32, 32, 3), np.uint8), np.zeros((2, 32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="one frame"):
        model.encode(obs[0], next_obs[0])
    with pytest.raises(ValueError, match=r"\(B, 3, H, W\)"):
        model.encode(torch.rand(2, 16, 16, 3), torch.rand(2, 16, 16, 3))
    nan_frames = np.full((2, 16, 16, 3), np.nan, np.float32)
    with pytest.raises(ValueError, match="NaN"):
        model.encode(nan_frames, nan_frames)
    with pytest.raises(ValueError, match="batch sizes differ"):
        model.encode(obs[:2], next_obs[:3])
    with pytest.raises(ValueError, match=r"z must have shape \(B, 4\)"):
        model.predict(obs[:2], np.zeros((2, 5), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        model.predict(obs[:1], np.full((1, 4), np.nan, np.float32))


def test_cfd_ae_cannot_predict(square_pairs):
    model = build(tiny_config(paradigm="cfd_ae"))
    assert model.can_predict is False
    z = model.encode(square_pairs[0], square_pairs[1])
    with pytest.raises(ValueError, match="cannot predict frames"):
        model.predict(square_pairs[0], z)


@pytest.mark.parametrize("delta", ["rgb", "dino", "flow"])
def test_cfd_ae_deltas(delta, square_pairs):
    model = build(tiny_config(paradigm="cfd_ae", delta=delta))
    _, stats = model.compute_loss(to_tensor(square_pairs[0]), to_tensor(square_pairs[1]))
    assert torch.isfinite(stats["delta_loss"]) and stats["delta_loss"] > 0


def test_precomputed_flow_is_used(square_pairs):
    obs, next_obs = to_tensor(square_pairs[0][:4]), to_tensor(square_pairs[1][:4])
    model = build(tiny_config(paradigm="laof", regularizer="ae")).eval()
    _, estimated = model.compute_loss(obs, next_obs)
    _, zero_flow = model.compute_loss(obs, next_obs, flow=torch.zeros(4, 2, IMAGE_SIZE, IMAGE_SIZE))
    assert zero_flow["recon_loss"] == pytest.approx(estimated["recon_loss"])
    assert zero_flow["flow_loss"] != pytest.approx(estimated["flow_loss"])
    with pytest.raises(ValueError, match="precomputed flow must have shape"):
        model.compute_loss(obs, next_obs, flow=torch.zeros(4, 2, 8, 8))


@pytest.mark.parametrize("paradigm", ["lapo", "como", "cfd_ae"])
def test_spatiotemporal_transformer_backbone_trains(paradigm, square_pairs):
    config = tiny_config(
        paradigm=paradigm, regularizer="vae", backbone="st_transformer", width=16, depth=2, num_heads=2, patch_size=4
    )
    model = build(config)
    obs, next_obs = to_tensor(square_pairs[0]), to_tensor(square_pairs[1])
    history = _train(model, obs, next_obs, steps=20)
    assert history[-1]["method_loss"] < history[0]["method_loss"]
    assert model.encode(square_pairs[0][:3], square_pairs[1][:3]).shape == (3, 4)


def test_build_rejects_non_config():
    with pytest.raises(TypeError, match="LAMConfig"):
        build({"paradigm": "lapo"})


@pytest.mark.parametrize("backbone", ["conv", "st_transformer"])
@pytest.mark.parametrize("paradigm", PARADIGMS)
def test_every_trainable_parameter_gets_a_gradient(paradigm, backbone, square_pairs):
    # DistributedDataParallel (without find_unused_parameters) fails on parameters outside the graph.
    extra = dict(width=16, depth=1, num_heads=2, patch_size=4) if backbone == "st_transformer" else {}
    for regularizer in ("vq", "vae"):
        model = build(tiny_config(paradigm=paradigm, regularizer=regularizer, backbone=backbone, **extra))
        loss, _ = model.compute_loss(to_tensor(square_pairs[0][:4]), to_tensor(square_pairs[1][:4]))
        loss.backward()
        unused = [name for name, p in model.named_parameters() if p.requires_grad and p.grad is None]
        assert unused == [], unused


@pytest.mark.parametrize("backbone", ["conv", "st_transformer"])
def test_untrained_fdm_nearly_copies_and_stays_in_range(backbone, square_pairs):
    extra = dict(width=16, depth=1, num_heads=2, patch_size=4) if backbone == "st_transformer" else {}
    model = build(tiny_config(backbone=backbone, **extra))
    obs = to_tensor(square_pairs[0])
    with torch.no_grad():
        predicted = model.fdm(obs, torch.randn(len(obs), 4))
    # the copy gate starts at sigmoid(-3): at most ~5% of the way from o_t to mid-grey
    assert float((predicted - obs).abs().max()) <= 0.5 * 0.05
    with torch.no_grad():
        model.fdm.out.weight.normal_(std=5.0) if backbone == "conv" else model.fdm.head.weight.normal_(std=5.0)
        wild = model.fdm(obs, torch.randn(len(obs), 4))
    assert float(wild.min()) >= 0.0 and float(wild.max()) <= 1.0  # a convex blend never leaves [0, 1]


def test_conv_models_keep_channels_last_weights_with_unchanged_outputs(square_pairs):
    obs, next_obs, _ = square_pairs
    model = build(tiny_config(regularizer="vae")).eval()
    convs = [m.weight for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    assert convs and all(w.is_contiguous(memory_format=torch.channels_last) and not w.is_contiguous() for w in convs)
    reference = build(tiny_config(regularizer="vae")).eval()
    reference.load_state_dict(model.state_dict())
    reference.to(memory_format=torch.contiguous_format)
    assert all(m.weight.is_contiguous() for m in reference.modules() if isinstance(m, torch.nn.Conv2d))
    z = model.encode(obs, next_obs)
    np.testing.assert_allclose(z, reference.encode(obs, next_obs), atol=1e-5)
    np.testing.assert_allclose(model.predict(obs, z), reference.predict(obs, z), atol=1e-5)


def test_uint8_torch_frames_give_the_numpy_results(square_pairs):
    obs, next_obs, _ = square_pairs
    model = build(tiny_config(regularizer="vq")).eval()
    z = model.encode(obs, next_obs)
    np.testing.assert_allclose(model.encode(torch.from_numpy(obs), torch.from_numpy(next_obs)).numpy(), z, atol=1e-6)
    np.testing.assert_allclose(
        model.predict(torch.from_numpy(obs), torch.from_numpy(z)).permute(0, 2, 3, 1).numpy(), model.predict(obs, z), atol=1e-6
    )
