"""DecoderConfig / FitConfig validation and round trips."""

import pytest

from latent_gym.decoders import DecoderConfig, FitConfig


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"latent_dim": 0}, "latent_dim must be an int >= 1, got 0"),
        ({"action_dim": 2.5}, "action_dim must be an int >= 1, got 2.5"),
        ({"kind": "transformer"}, "kind must be one of .* got 'transformer'"),
        ({"hidden_sizes": (64, -1)}, "every hidden size must be an int >= 1, got -1"),
        ({"hidden_sizes": ()}, r"at least one hidden size, got hidden_sizes=\(\)"),
        ({"obs_image_size": 8}, "obs_image_size must be an int >= 16, got 8"),
    ],
)
def test_bad_decoder_config_values_are_quoted(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DecoderConfig(**{"latent_dim": 4, "action_dim": 2, **kwargs})


def test_linear_decoders_need_no_hidden_sizes_and_configs_round_trip():
    config = DecoderConfig(4, 2, kind="linear", hidden_sizes=[], condition_on_obs=True)
    assert DecoderConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match=r"unknown decoder config field\(s\) \['depth'\]"):
        DecoderConfig.from_dict({**config.to_dict(), "depth": 3})


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"steps": 0}, "steps"),
        ({"lr": float("nan")}, "lr"),
        ({"val_fraction": 1.0}, "val_fraction"),
        ({"range_quantile": 0.5}, "range_quantile"),
        ({"batch_size": -3}, "batch_size"),
    ],
)
def test_bad_fit_config_values_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FitConfig(**kwargs)
