"""Decoder checkpoints: a config.json + model.safetensors directory, round trip and clear errors."""

import json

import numpy as np
import pytest
import torch

from latent_gym.decoders import DecoderConfig, LatentActionDecoder, load_decoder, read_decoder_info, save_decoder


def random_decoder(condition_on_obs: bool) -> LatentActionDecoder:
    torch.manual_seed(0)
    decoder = LatentActionDecoder(DecoderConfig(4, 3, hidden_sizes=(8, 8), condition_on_obs=condition_on_obs, obs_image_size=16))
    rng = np.random.default_rng(0)
    decoder.set_statistics(rng.normal(2, 3, (50, 4)), rng.normal(0, 0.5, (50, 3)), range_quantile=0.05)
    return decoder.eval()


@pytest.mark.parametrize("condition_on_obs", [False, True])
def test_round_trip_gives_identical_actions_and_keeps_the_report(tmp_path, condition_on_obs):
    decoder = random_decoder(condition_on_obs)
    directory = save_decoder(decoder, tmp_path / "decoder", {"val": {"mse": 0.25}})
    assert sorted(p.name for p in directory.iterdir()) == ["config.json", "model.safetensors"]
    loaded = load_decoder(directory)
    latents = np.random.default_rng(1).uniform(-1, 1, (5, 4))
    frames = np.random.default_rng(2).integers(0, 256, (5, 20, 20, 3), dtype=np.uint8) if condition_on_obs else None
    np.testing.assert_array_equal(loaded.decode(latents, frames), decoder.decode(latents, frames))
    assert loaded.config == decoder.config and loaded.checkpoint_extra == {"report": {"val": {"mse": 0.25}}}
    info = read_decoder_info(directory)
    assert (info["format"], info["version"]) == ("latent_gym.decoder", 2)


def test_resaving_a_loaded_decoder_keeps_its_report(tmp_path):
    save_decoder(random_decoder(False), tmp_path / "a", {"val": {"mse": 0.5}})
    save_decoder(load_decoder(tmp_path / "a"), tmp_path / "b")
    assert read_decoder_info(tmp_path / "b")["extra"] == {"report": {"val": {"mse": 0.5}}}


@pytest.mark.parametrize("named", ["decoder", "decoder.safetensors", "decoder.json"])
def test_the_old_two_file_layout_says_how_to_refit(tmp_path, named):
    (tmp_path / "decoder.safetensors").write_bytes(b"")
    (tmp_path / "decoder.json").write_text(json.dumps({"format": "latent_gym.decoder", "version": 1}))
    with pytest.raises(FileNotFoundError, match="old two-file layout.*latent-gym fit-decoder"):
        load_decoder(tmp_path / named)


def test_missing_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="checkpoint directory not found.*absent"):
        load_decoder(tmp_path / "absent")
    save_decoder(random_decoder(False), tmp_path / "d")
    (tmp_path / "d" / "model.safetensors").unlink()
    with pytest.raises(FileNotFoundError, match="no model.safetensors"):
        load_decoder(tmp_path / "d")
    (tmp_path / "d" / "config.json").unlink()
    with pytest.raises(FileNotFoundError, match="no config.json"):
        load_decoder(tmp_path / "d")


def test_corrupt_or_mismatched_checkpoints_give_clear_errors(tmp_path):
    save_decoder(random_decoder(False), tmp_path / "d")
    json_path = tmp_path / "d" / "config.json"
    document = json.loads(json_path.read_text())

    (tmp_path / "d" / "model.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(ValueError, match="corrupt or not a safetensors file"):
        load_decoder(tmp_path / "d")

    save_decoder(random_decoder(False), tmp_path / "d")
    json_path.write_text(json.dumps({**document, "config": {**document["config"], "action_dim": 5}}))
    with pytest.raises(ValueError, match="does not match config.json"):
        load_decoder(tmp_path / "d")

    json_path.write_text(json.dumps({**document, "config": {**document["config"], "kind": "tree"}}))
    with pytest.raises(ValueError, match="invalid config: kind must be one of.*'tree'"):
        load_decoder(tmp_path / "d")

    json_path.write_text("{ truncated")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_decoder(tmp_path / "d")

    json_path.write_text(json.dumps({"format": "latent_gym.lam", "version": 2, "config": {}}))
    with pytest.raises(ValueError, match="not a latent_gym.decoder checkpoint"):
        load_decoder(tmp_path / "d")

    json_path.write_text(json.dumps({**document, "version": 9}))
    with pytest.raises(ValueError, match="version 9"):
        load_decoder(tmp_path / "d")


def test_a_save_that_fails_halfway_leaves_no_checkpoint(tmp_path, monkeypatch):
    from pathlib import Path

    decoder = LatentActionDecoder(DecoderConfig(latent_dim=4, action_dim=2))
    original = Path.write_text

    def failing_write_text(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", failing_write_text)
    with pytest.raises(OSError, match="disk full"):
        save_decoder(decoder, tmp_path / "decoder")
    monkeypatch.setattr(Path, "write_text", original)
    assert not any((tmp_path / "decoder").iterdir())
    save_decoder(decoder, tmp_path / "decoder")
    assert sorted(p.name for p in (tmp_path / "decoder").iterdir()) == ["config.json", "model.safetensors"]
