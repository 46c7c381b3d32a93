"""train_policy(..., pretrain_only=True): the pretraining alone, which DAP and LAP then share."""

import pytest

from fakes.policies import tiny_policy, tiny_stage
from latent_gym.policies import TrainPolicyConfig, load_policy, train_policy
from latent_gym.policies.strategy_training import PRETRAIN_DIR


def _config(strategy, out, demos, videos, lam, **overrides):
    return TrainPolicyConfig(
        strategy=strategy, demos=str(demos), out=str(out), videos=str(videos), lam=str(lam),
        policy=tiny_policy(), stage=tiny_stage(steps=4), pretrain=tiny_stage(steps=4), **overrides,
    )  # fmt: skip


def test_pretraining_alone_serves_dap_and_lap(tmp_path, demos, videos, lam_dir):
    result = train_policy(_config("dap", tmp_path / "stage2", demos, videos, lam_dir), pretrain_only=True)
    assert result.final is None and result.pretraining.steps == 4
    assert sorted(p.name for p in (tmp_path / "stage2").iterdir()) == [PRETRAIN_DIR]
    assert load_policy(tmp_path / "stage2" / PRETRAIN_DIR).config.head == "latent"
    for strategy in ("dap", "lap"):
        pretrained = str(tmp_path / "stage2" / PRETRAIN_DIR)
        final = train_policy(_config(strategy, tmp_path / strategy, demos, videos, lam_dir, pretrained=pretrained))
        assert final.pretraining is None and final.final.steps == 4


def test_pretrain_only_needs_a_strategy_with_pretraining(tmp_path, demos, videos, lam_dir):
    with pytest.raises(ValueError, match="pretrain_only needs a strategy with pretraining and no --pretrained, got 'jap'"):
        train_policy(_config("jap", tmp_path / "jap", demos, videos, lam_dir), pretrain_only=True)
