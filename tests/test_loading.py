"""``latent_gym.load``: one call for every checkpoint, dispatched on the format its config.json names."""

import json

import pytest
import torch

import latent_gym
from fakes.policies import tiny_policy


def _saved(kind: str, directory):
    """A tiny model of ``kind`` saved at ``directory``, and the class it is."""
    torch.manual_seed(0)
    if kind == "lam":
        from latent_gym.lam import LAMConfig, LatentActionModelModule, build

        model, cls = build(LAMConfig(regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2)), LatentActionModelModule
    elif kind == "decoder":
        from latent_gym.decoders import DecoderConfig, LatentActionDecoder

        model, cls = LatentActionDecoder(DecoderConfig(4, 3, hidden_sizes=(8,))), LatentActionDecoder
    else:
        from latent_gym.policies import Policy

        model, cls = Policy(tiny_policy(head="action", action_dim=2, instructions=("press",))), Policy
    model.save(directory, extra={"note": kind})
    return model, cls


@pytest.mark.parametrize("kind", ["lam", "decoder", "policy"])
def test_load_rebuilds_each_kind_with_its_weights(tmp_path, kind):
    model, cls = _saved(kind, tmp_path / kind)
    loaded = latent_gym.load(tmp_path / kind)
    assert isinstance(loaded, cls) and not loaded.training
    assert loaded.checkpoint_extra == {"note": kind}
    for name, tensor in model.checkpoint_state().items():
        torch.testing.assert_close(loaded.checkpoint_state()[name], tensor)


def test_the_one_kind_faces_agree_with_load(tmp_path):
    from latent_gym.decoders import load_decoder
    from latent_gym.lam import load as load_lam
    from latent_gym.policies import load_policy

    for kind, face in (("lam", load_lam), ("decoder", load_decoder), ("policy", load_policy)):
        _saved(kind, tmp_path / kind)
        assert type(face(tmp_path / kind)) is type(latent_gym.load(tmp_path / kind))
    with pytest.raises(ValueError, match="is not a latent_gym.lam checkpoint"):
        load_lam(tmp_path / "decoder")


def test_an_unknown_format_or_a_missing_folder_is_named(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "config.json").write_text(json.dumps({"format": "someone.else", "config": {}}))
    with pytest.raises(ValueError, match=r"format 'someone.else'; latent_gym.load reads latent_gym.lam, latent_gym.decoder"):
        latent_gym.load(tmp_path / "other")
    with pytest.raises(FileNotFoundError, match="checkpoint directory not found"):
        latent_gym.load(tmp_path / "missing")
