"""PolicyConfig / StageConfig validation and round trips."""

import pytest

from latent_gym.policies import Policy, PolicyConfig, StageConfig


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"head": "both"}, "head must be one of"),
        ({"backbone": "mlp"}, "backbone must be one of"),
        ({"chunk_size": 0}, "chunk_size must be an int >= 1"),
        ({"chunk_size": 4, "action_steps": 5}, "cannot exceed chunk_size"),
        ({"execution": "closed"}, "execution must be one of"),
        ({"image_size": 8}, "image_size must be >= 16"),
    ],
)
def test_bad_policy_config_names_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        PolicyConfig(**overrides)


def test_a_model_needs_the_sizes_its_head_predicts():
    with pytest.raises(ValueError, match="action_dim must be >= 1"):
        Policy(PolicyConfig(head="action"))
    with pytest.raises(ValueError, match="latent_dim must be >= 1"):
        Policy(PolicyConfig(head="latent-action", action_dim=7))


def test_configs_round_trip_through_dicts():
    config = PolicyConfig(head="joint", action_dim=7, latent_dim=8, instructions=("lift the cube",), head_hidden=(32,))
    assert PolicyConfig.from_dict(config.to_dict()) == config
    stage = StageConfig(steps=7, random_shift=0)
    assert StageConfig.from_dict(stage.to_dict()) == stage
    with pytest.raises(ValueError, match="unknown PolicyConfig field"):
        PolicyConfig.from_dict({**config.to_dict(), "colour": 1})


@pytest.mark.parametrize(
    "overrides, message", [({"steps": 0}, "steps"), ({"min_lr_ratio": 2.0}, "min_lr_ratio"), ({"head_lr": -1}, "head_lr")]
)
def test_bad_stage_config_names_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        StageConfig(**overrides)
