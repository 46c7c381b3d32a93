"""save/load round trips and the errors of broken checkpoints."""

import json

import numpy as np
import pytest
import torch

from fakes import tiny_config, to_tensor
from latent_gym.lam import build, load, read_checkpoint_info, save


def _trained(config, square_pairs, steps=3):
    model = build(config)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-2)
    for _ in range(steps):
        loss, _ = model.compute_loss(to_tensor(square_pairs[0]), to_tensor(square_pairs[1]))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return model.eval()


@pytest.mark.parametrize(
    "settings",
    [
        dict(paradigm="lapo", regularizer="vae"),
        dict(paradigm="laof", regularizer="vq", regularizer_options={"ema_decay": 0.9}),
        dict(paradigm="como", regularizer="sigreg"),
        dict(paradigm="cfd_ae", regularizer="sparsity", delta="dino"),
        dict(paradigm="lapo", regularizer="ae", backbone="st_transformer", width=16, depth=1, num_heads=2, patch_size=4),
    ],
)
def test_round_trip_gives_identical_outputs(settings, square_pairs, tmp_path):
    obs, next_obs, _ = square_pairs
    model = _trained(tiny_config(**settings), square_pairs)
    save(model, tmp_path / "ckpt", extra={"step": 3, "val": {"recon": 0.1}})
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["config.json", "model.safetensors"]
    restored = load(tmp_path / "ckpt")
    assert restored.config == model.config and not restored.training
    assert restored.checkpoint_extra == {"step": 3, "val": {"recon": 0.1}}
    z = model.encode(obs, next_obs)
    np.testing.assert_array_equal(restored.encode(obs, next_obs), z)
    if model.can_predict:
        np.testing.assert_array_equal(restored.predict(obs, z), model.predict(obs, z))
    for key, value in model.state_dict().items():
        assert torch.equal(restored.state_dict()[key], value), key


def test_missing_directory_and_files(tmp_path, square_pairs):
    with pytest.raises(FileNotFoundError, match="checkpoint directory not found"):
        load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no config.json"):
        load(tmp_path / "empty")
    save(build(tiny_config()), tmp_path / "ckpt")
    (tmp_path / "ckpt" / "model.safetensors").unlink()
    with pytest.raises(FileNotFoundError, match="no model.safetensors"):
        load(tmp_path / "ckpt")


def test_corrupt_weights_and_config(tmp_path):
    save(build(tiny_config()), tmp_path / "ckpt")
    weights = tmp_path / "ckpt" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt or not a safetensors file"):
        load(tmp_path / "ckpt")
    (tmp_path / "ckpt" / "config.json").write_text("{oops")
    with pytest.raises(ValueError, match="not valid JSON"):
        load(tmp_path / "ckpt")
    (tmp_path / "ckpt" / "config.json").write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="not a latent_gym.lam checkpoint"):
        read_checkpoint_info(tmp_path / "ckpt")


def test_config_weights_mismatch(tmp_path):
    save(build(tiny_config(latent_dim=4)), tmp_path / "ckpt")
    config_path = tmp_path / "ckpt" / "config.json"
    document = json.loads(config_path.read_text())
    document["config"]["latent_dim"] = 6
    config_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="does not match config.json.*shape mismatches"):
        load(tmp_path / "ckpt")
    document["config"]["latent_dim"] = 4
    document["config"]["paradigm"] = "laof"
    config_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="missing.*flow_decoder"):
        load(tmp_path / "ckpt")
    document["config"]["paradigm"] = "warp"
    config_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="invalid config.*'warp'"):
        load(tmp_path / "ckpt")


def test_extra_must_be_json(tmp_path):
    with pytest.raises(ValueError, match="JSON-serializable"):
        save(build(tiny_config()), tmp_path / "ckpt", extra={"bad": object()})


def test_dinov2_weights_stay_out_of_the_checkpoint(tmp_path, square_pairs):
    from safetensors import safe_open
    from test_deltas import _tiny_dinov2_state

    weights = tmp_path / "dinov2.pth"
    torch.save(_tiny_dinov2_state(), weights)
    model = build(tiny_config(paradigm="como", dinov2_weights=str(weights), dinov2_input_size=28)).eval()
    save(model, tmp_path / "ckpt")
    with safe_open(str(tmp_path / "ckpt" / "model.safetensors"), "pt") as stored:
        assert not any(".vit." in key for key in stored.keys())
    restored = load(tmp_path / "ckpt")  # the frozen ViT comes back from dinov2_weights
    obs, next_obs, _ = square_pairs
    np.testing.assert_array_equal(restored.encode(obs, next_obs), model.encode(obs, next_obs))


def test_a_version_1_checkpoint_with_flat_regularizer_fields_still_loads(tmp_path, square_pairs):
    model = build(tiny_config(regularizer="vq", regularizer_options={"codebook_size": 8})).eval()
    save(model, tmp_path / "ckpt")
    config_path = tmp_path / "ckpt" / "config.json"
    document = json.loads(config_path.read_text())
    # How version 1 wrote it: "format_version", and every regularizer's options as flat fields.
    del document["version"], document["config"]["regularizer_options"]
    document.update(format_version=1)
    document["config"].update(
        vq_codebook_size=8,
        vq_beta=0.25,
        vq_ema_decay=None,
        vq_dead_code_threshold=0.01,
        sigreg_num_projections=256,
        sparsity_l1=0.01,
        vcm_mean=0.1,
    )
    config_path.write_text(json.dumps(document))
    restored = load(tmp_path / "ckpt")
    assert restored.config == model.config
    np.testing.assert_array_equal(restored.encode(*square_pairs[:2]), model.encode(*square_pairs[:2]))
    document["format_version"] = 7
    config_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="version None; this latent_gym reads version 2"):
        load(tmp_path / "ckpt")
