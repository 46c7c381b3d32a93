"""Optical flow backends, frozen feature encoders (random conv, DINOv2 loader) and deltas."""

import numpy as np
import pytest
import torch

from fakes import tiny_config, to_tensor
from latent_gym.lam import FlowEstimator
from latent_gym.lam.deltas import RandomConvFeatures, build_delta
from latent_gym.lam.deltas.dinov2 import DinoV2Features, DinoV2ViT, load_dinov2_state_dict_file


def _textured_shift(dx, dy, size=48):
    rng = np.random.default_rng(0)
    texture = (rng.uniform(size=(size // 4, size // 4, 3)) * 255).astype(np.uint8)
    big = np.kron(texture, np.ones((4, 4, 1), np.uint8))
    shifted = np.roll(big, shift=(dy, dx), axis=(0, 1))
    return big[None], shifted[None]


@pytest.mark.parametrize("backend", ["dis", "farneback"])
def test_opencv_flow_recovers_a_shift(backend):
    first, second = _textured_shift(dx=2, dy=-1)
    flow = FlowEstimator(backend)(first, second)
    assert flow.shape == (1, 2, 48, 48) and flow.dtype == torch.float32
    centre = flow[0, :, 12:36, 12:36].reshape(2, -1).median(dim=1).values
    np.testing.assert_allclose(centre.numpy(), [2.0, -1.0], atol=0.5)


def test_flow_accepts_float_tensors_like_uint8():
    first, second = _textured_shift(dx=1, dy=1)
    estimator = FlowEstimator("dis")
    np.testing.assert_allclose(
        estimator(to_tensor(first), to_tensor(second)).numpy(), estimator(first, second).numpy(), atol=1e-5
    )


def test_raft_needs_local_weights_and_torchvision(tmp_path):
    with pytest.raises(ValueError, match="raft_weights"):
        FlowEstimator("raft")
    with pytest.raises(FileNotFoundError, match="RAFT weights file not found"):
        FlowEstimator("raft", raft_weights=str(tmp_path / "raft.pth"))
    weights = tmp_path / "raft.pth"
    torch.save({}, weights)
    try:
        import torchvision  # noqa: F401
    except Exception:
        with pytest.raises(ImportError, match="torchvision built for the installed torch"):
            FlowEstimator("raft", raft_weights=str(weights))
    with pytest.raises(ValueError, match="flow backend must be one of"):
        FlowEstimator("lucas-kanade")


def test_sea_raft_needs_ptlflow_and_a_local_checkpoint_and_is_never_a_stand_in(tmp_path):
    with pytest.raises(ValueError, match="'sea_raft' needs raft_weights: a local ptlflow SEA-RAFT checkpoint"):
        FlowEstimator("sea_raft")
    with pytest.raises(FileNotFoundError, match="SEA-RAFT checkpoint file not found"):
        FlowEstimator("sea_raft", raft_weights=str(tmp_path / "sea_raft_s.ckpt"))
    checkpoint = tmp_path / "sea_raft_s.ckpt"
    checkpoint.write_bytes(b"")
    try:
        import ptlflow  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"needs the ptlflow package \(pip install ptlflow\)"):
            FlowEstimator("sea_raft", raft_weights=str(checkpoint))


def test_random_conv_features_are_seeded_and_frozen():
    images = torch.rand(2, 3, 16, 16)
    first, again, other = RandomConvFeatures(16, 8, seed=1), RandomConvFeatures(16, 8, seed=1), RandomConvFeatures(16, 8, seed=2)
    assert first(images).shape == (2, 8, 4, 4)
    assert torch.equal(first(images), again(images)) and not torch.equal(first(images), other(images))
    assert list(first.parameters()) == [] and len(first.state_dict()) == 3  # buffers: saved, never trained


@pytest.mark.parametrize("kind, channels, size", [("rgb", 3, 16), ("dino", 8, 4), ("flow", 2, 16)])
def test_delta_extractor_shapes(kind, channels, size):
    extractor = build_delta(kind, tiny_config(paradigm="cfd_ae", delta=kind))
    obs = torch.rand(3, 3, 16, 16)
    delta = extractor(obs, obs.flip(-1))
    assert delta.shape == (3, channels, size, size) and (extractor.channels, extractor.size) == (channels, size)
    assert torch.count_nonzero(extractor(obs, obs)) == 0  # no change, no difference


def _tiny_dinov2_state(dim=16, depth=2, grid=4, chunked=False):
    model = DinoV2ViT(dim, depth, 1 + grid * grid)
    state = {}
    for key, value in model.state_dict().items():  # rename to the official DINOv2 layout
        key = key.replace("patch_embed.", "patch_embed.proj.").replace(".qkv.", ".attn.qkv.")
        key = key.replace(".proj.", ".attn.proj.") if key.startswith("blocks") else key
        key = key.replace(".fc1.", ".mlp.fc1.").replace(".fc2.", ".mlp.fc2.")
        key = key.replace(".ls1", ".ls1.gamma").replace(".ls2", ".ls2.gamma")
        if chunked and key.startswith("blocks."):
            key = "blocks.0." + key[len("blocks.") :]
        state[key] = torch.randn_like(value) * 0.1
    state["mask_token"] = torch.zeros(1, dim)
    return state


@pytest.mark.parametrize("suffix, chunked", [(".pth", False), (".safetensors", False), (".pth", True)])
def test_dinov2_loads_official_layout_state_dicts(tmp_path, suffix, chunked):
    state = _tiny_dinov2_state(chunked=chunked)
    path = tmp_path / f"dinov2_tiny{suffix}"
    if suffix == ".safetensors":
        from safetensors.torch import save_file

        save_file(state, str(path))
    else:
        torch.save(state, path)
    vit = load_dinov2_state_dict_file(path)
    assert vit.dim == 16 and len(vit.blocks) == 2
    key = "blocks.0.0.attn.qkv.weight" if chunked else "blocks.0.attn.qkv.weight"
    assert torch.equal(vit.blocks[0].qkv.weight, state[key])
    features = DinoV2Features(str(path), input_size=56)  # 4x4 patches; position table interpolated
    images = torch.rand(2, 3, 16, 16)
    out = features(images)
    assert out.shape == (2, 16, 4, 4) and torch.isfinite(out).all()
    assert not torch.allclose(out[0], out[1])
    config = tiny_config(paradigm="como", dinov2_weights=str(path), dinov2_input_size=28)
    assert build_delta("dino", config)(images, images.flip(-1)).shape == (2, 16, 2, 2)


def test_dinov2_errors(tmp_path):
    with pytest.raises(ValueError, match="local weights path"):
        DinoV2Features("")
    with pytest.raises(FileNotFoundError, match="DINOv2 weights not found"):
        DinoV2Features(str(tmp_path / "missing.pth"))
    bogus = tmp_path / "bogus.pth"
    torch.save({"weight": torch.zeros(2)}, bogus)
    with pytest.raises(ValueError, match="not a DINOv2 ViT state dict"):
        DinoV2Features(str(bogus))
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"not a tensor file")
    with pytest.raises(ValueError, match="cannot read DINOv2 weights"):
        DinoV2Features(str(garbage))
    with pytest.raises(ValueError, match="no hubconf.py"):
        DinoV2Features(str(tmp_path))
