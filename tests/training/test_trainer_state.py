import json
import random

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from latent_gym.training import trainer_state as ckpt


def _trained_optimizer():
    torch.manual_seed(0)
    layer = torch.nn.Linear(3, 2)
    optimizer = torch.optim.AdamW(layer.parameters(), lr=1e-2, betas=(0.8, 0.95))
    for _ in range(3):
        optimizer.zero_grad()
        layer(torch.randn(4, 3)).pow(2).mean().backward()
        optimizer.step()
    return layer, optimizer


def _save_weights(folder):
    save_file({"w": torch.ones(2)}, str(folder / ckpt.MODEL_WEIGHTS))


def test_optimizer_state_survives_the_tensor_json_split():
    layer, optimizer = _trained_optimizer()
    tensors, meta = ckpt.optimizer_state_split(optimizer)
    meta = json.loads(json.dumps(meta))  # it must survive JSON
    fresh = torch.optim.AdamW(layer.parameters(), lr=1.0)
    fresh.load_state_dict(ckpt.optimizer_state_join(tensors, meta))
    before, after = optimizer.state_dict(), fresh.state_dict()
    assert after["param_groups"][0]["betas"] == (0.8, 0.95)
    for index, state in before["state"].items():
        for name, value in state.items():
            assert torch.equal(torch.as_tensor(value), torch.as_tensor(after["state"][index][name]))


def test_rng_state_restores_every_generator():
    tensors, meta = ckpt.capture_rng_state()
    meta = json.loads(json.dumps(meta))
    expected = (torch.rand(3), np.random.rand(3), random.random())
    ckpt.restore_rng_state(tensors, meta)
    again = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(expected[0], again[0])
    assert np.array_equal(expected[1], again[1])
    assert expected[2] == again[2]


def test_save_then_read_round_trip(tmp_path):
    _, optimizer = _trained_optimizer()
    ckpt.save_checkpoint(
        tmp_path, _save_weights, optimizer, [ckpt.capture_rng_state()], {"step": 7, "history": [{"split": "train", "step": 7}]}
    )
    state, tensors = ckpt.read_checkpoint(tmp_path)
    assert state["step"] == 7 and state["history"][0]["step"] == 7
    assert ckpt.rng_state_of_rank(state, tensors, 0) is not None
    assert ckpt.rng_state_of_rank(state, tensors, 1) is None
    assert not (tmp_path / ".checkpoint-staging").exists()
    assert not list(tmp_path.glob("*.pkl")) and not list(tmp_path.glob("*.pt"))


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="trainer_state.json is missing"):
        ckpt.read_checkpoint(tmp_path)


@pytest.mark.parametrize("damage", ["truncate_weights", "garble_json", "truncate_state"])
def test_corrupt_checkpoints_are_detected(tmp_path, damage):
    _, optimizer = _trained_optimizer()
    ckpt.save_checkpoint(tmp_path, _save_weights, optimizer, [ckpt.capture_rng_state()], {"step": 1})
    target = {"truncate_weights": ckpt.MODEL_WEIGHTS, "garble_json": ckpt.STATE_JSON, "truncate_state": ckpt.STATE_TENSORS}[
        damage
    ]
    path = tmp_path / target
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(ckpt.CheckpointError, match="corrupt checkpoint"):
        ckpt.read_checkpoint(tmp_path)
