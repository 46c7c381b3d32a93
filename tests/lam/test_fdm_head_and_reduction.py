"""LAMConfig.fdm_head (gated copy or plain frame prediction) and recon_reduction (mean or sum)."""

import json

import numpy as np
import pytest
import torch

from fakes import tiny_config, to_tensor
from latent_gym.lam import build, load, save


@pytest.mark.parametrize("backbone", ["conv", "st_transformer"])
def test_plain_head_predicts_the_frame_not_a_copy(backbone, square_pairs):
    extra = dict(width=16, depth=1, num_heads=2, patch_size=4) if backbone == "st_transformer" else {}
    gated = build(tiny_config(backbone=backbone, **extra))
    plain = build(tiny_config(backbone=backbone, fdm_head="plain", **extra))
    obs = to_tensor(square_pairs[0])
    z = torch.randn(len(obs), 4)
    with torch.no_grad():
        copied, predicted = gated.fdm(obs, z), plain.fdm(obs, z)
    assert float((copied - obs).abs().max()) <= 0.5 * 0.05  # the gate starts nearly closed
    # the plain head starts at mid-grey everywhere: it has to learn the whole frame
    np.testing.assert_allclose(predicted.numpy(), 0.5, atol=1e-6)
    head = plain.fdm.out if backbone == "conv" else plain.fdm.head
    assert head.out_features == 16 * 3 if backbone != "conv" else head.out_channels == 3


def test_plain_head_learns(square_pairs):
    obs, next_obs = to_tensor(square_pairs[0]), to_tensor(square_pairs[1])
    model = build(tiny_config(fdm_head="plain", regularizer="ae"))
    optimizer = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(30):
        loss, _ = model.compute_loss(obs, next_obs)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    assert np.mean(losses[-3:]) < 0.5 * np.mean(losses[:3])


@pytest.mark.parametrize(("paradigm", "elements"), [("lapo", 3 * 16 * 16), ("laof", 3 * 16 * 16), ("cfd_ae", 3 * 16 * 16)])
def test_sum_reduction_is_the_mean_times_the_elements(paradigm, elements, square_pairs):
    obs, next_obs = to_tensor(square_pairs[0]), to_tensor(square_pairs[1])
    torch.manual_seed(0)
    mean = build(tiny_config(paradigm=paradigm, regularizer="ae")).eval()
    torch.manual_seed(0)
    summed = build(tiny_config(paradigm=paradigm, regularizer="ae", recon_reduction="sum")).eval()
    _, by_mean = mean.compute_loss(obs, next_obs)
    _, by_sum = summed.compute_loss(obs, next_obs)
    term = "delta_loss" if paradigm == "cfd_ae" else "recon_loss"
    assert mean.reconstruction_elements == elements
    assert float(by_sum[term]) == pytest.approx(float(by_mean[term]) * elements, rel=1e-4)
    if paradigm == "laof":  # the flow term follows the same reduction (2 H W elements)
        assert float(by_sum["flow_loss"]) == pytest.approx(float(by_mean["flow_loss"]) * 2 * 16 * 16, rel=1e-4)


def test_effective_strength_against_a_summed_reconstruction():
    mean = build(tiny_config(regularizer="vae", reg_weight=1e-6))
    summed = build(tiny_config(regularizer="vae", reg_weight=1e-6, recon_reduction="sum"))
    assert mean.effective_reg_strength == pytest.approx(1e-6 * 3 * 16 * 16)
    assert summed.effective_reg_strength == pytest.approx(1e-6)
    dino = build(tiny_config(paradigm="cfd_ae", delta="dino"))  # random-conv features: 8 channels on a 4x4 grid
    assert dino.reconstruction_elements == 8 * 4 * 4


def test_bad_choices_are_quoted():
    with pytest.raises(ValueError, match="fdm_head must be one of \\['gated', 'plain'\\], got 'residual'"):
        tiny_config(fdm_head="residual")
    with pytest.raises(ValueError, match="recon_reduction must be one of \\['mean', 'sum'\\], got 'avg'"):
        tiny_config(recon_reduction="avg")


def test_checkpoints_record_the_head_and_scale_and_old_ones_load(tmp_path, square_pairs):
    model = build(tiny_config(fdm_head="plain")).eval()
    save(model, tmp_path / "new")
    document = json.loads((tmp_path / "new" / "config.json").read_text())
    assert document["config"]["fdm_head"] == "plain"
    assert document["loss_scale"] == {
        "recon_reduction": "mean",
        "reconstruction_elements": 768,
        "effective_reg_strength": pytest.approx(1e-7 * 768),
    }
    assert load(tmp_path / "new").config.fdm_head == "plain"
    # A checkpoint written before these fields existed reads as the gated head with mean reduction.
    old = build(tiny_config()).eval()
    save(old, tmp_path / "old")
    path = tmp_path / "old" / "config.json"
    document = json.loads(path.read_text())
    del document["config"]["fdm_head"], document["config"]["recon_reduction"], document["loss_scale"]
    path.write_text(json.dumps(document))
    restored = load(tmp_path / "old")
    assert (restored.config.fdm_head, restored.config.recon_reduction) == ("gated", "mean")
    obs, next_obs, _ = square_pairs
    z = old.encode(obs, next_obs)
    np.testing.assert_array_equal(restored.predict(obs, z), old.predict(obs, z))
