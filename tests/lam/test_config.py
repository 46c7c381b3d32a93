import pytest

from latent_gym.lam import REGULARIZERS, LAMConfig
from latent_gym.lam.regularizers import SparsityConfig


def test_defaults_follow_the_paper():
    config = LAMConfig()
    assert (config.paradigm, config.regularizer, config.latent_dim) == ("lapo", "vae", 32)
    assert config.effective_reg_weight == 1e-7
    sparsity = SparsityConfig()
    assert (sparsity.lambda_l1, sparsity.lambda_l2) == (0.01, 1.0)
    assert (sparsity.lambda_v, sparsity.lambda_c, sparsity.lambda_m) == (0.1, 0.001, 0.1)


@pytest.mark.parametrize("name, weight", [("ae", 0.0), ("vae", 1e-7), ("vq", 1.0), ("sparsity", 1e-5), ("sigreg", 1e-3)])
def test_reg_weight_none_takes_the_recommended_value(name, weight):
    assert LAMConfig(regularizer=name).effective_reg_weight == weight == REGULARIZERS[name].recommended_weight
    assert LAMConfig(regularizer=name, reg_weight=0.5).effective_reg_weight == 0.5


def test_delta_defaults_per_paradigm():
    assert LAMConfig(paradigm="lapo").effective_delta is None
    assert LAMConfig(paradigm="como").effective_delta == "dino"
    assert LAMConfig(paradigm="cfd_ae").effective_delta == "rgb"
    assert LAMConfig(paradigm="cfd_ae", delta="flow").needs_flow
    assert LAMConfig(paradigm="laof").needs_flow


def test_feature_encoder_auto_resolves_by_weights():
    assert LAMConfig(paradigm="como").effective_feature_encoder == "random_conv"
    assert LAMConfig(paradigm="como", dinov2_weights="/some/file.pth").effective_feature_encoder == "dinov2"


@pytest.mark.parametrize(
    "field, value",
    [
        ("paradigm", "genie"),
        ("regularizer", "l2"),
        ("backbone", "mlp"),
        ("latent_dim", 0),
        ("latent_dim", 2.5),
        ("reg_weight", -1.0),
        ("reg_weight", float("nan")),
        ("image_size", 4),
        ("flow_backend", "lk"),
        ("dinov2_input_size", 100),
        ("delta", "depth"),
    ],
)
def test_bad_values_are_quoted(field, value):
    with pytest.raises(ValueError, match=field) as error:
        LAMConfig(**{field: value})
    assert repr(value) in str(error.value)


def test_unknown_names_list_the_registered_ones():
    with pytest.raises(ValueError, match=r"regularizer must be one of .*got 'l2'"):
        LAMConfig(regularizer="l2")
    with pytest.raises(ValueError, match=r"paradigm must be one of .*got 'genie'"):
        LAMConfig(paradigm="genie")


@pytest.mark.parametrize(
    "regularizer, option, value",
    [
        ("vq", "ema_decay", 1.0),
        ("sigreg", "num_points", 16),
        ("sparsity", "lambda_m", -0.1),
        ("vq", "codebook_size", 1),
    ],
)
def test_bad_regularizer_options_are_quoted(regularizer, option, value):
    with pytest.raises(ValueError, match=f"regularizer_options.*{option}.*{value!r}"):
        LAMConfig(regularizer=regularizer, regularizer_options={option: value})


def test_options_of_another_regularizer_are_refused():
    with pytest.raises(ValueError, match=r"unknown 'vae' regularizer option field\(s\) \['codebook_size'\]"):
        LAMConfig(regularizer="vae", regularizer_options={"codebook_size": 8})


def test_version_1_flat_regularizer_fields_are_read_into_options():
    flat = {
        **LAMConfig(regularizer="vq").to_dict(),
        "vq_codebook_size": 16,
        "vq_ema_decay": 0.9,
        "sigreg_t_max": 2.0,
        "sparsity_l1": 0.5,
    }
    del flat["regularizer_options"]
    assert LAMConfig.from_dict(flat) == LAMConfig(regularizer="vq", regularizer_options={"codebook_size": 16, "ema_decay": 0.9})


def test_cross_field_checks():
    with pytest.raises(ValueError, match="delta='rgb' does not apply to paradigm='lapo'"):
        LAMConfig(paradigm="lapo", delta="rgb")
    with pytest.raises(ValueError, match="dinov2_weights"):
        LAMConfig(paradigm="como", feature_encoder="dinov2")
    with pytest.raises(ValueError, match="patch_size"):
        LAMConfig(backbone="st_transformer", image_size=20, patch_size=8)
    with pytest.raises(ValueError, match="depth"):
        LAMConfig(image_size=16, depth=5)


def test_json_round_trip():
    config = LAMConfig(paradigm="cfd_ae", delta="flow", regularizer="vq", reg_weight=0.3, regularizer_options={"ema_decay": 0.99})
    assert LAMConfig.from_json(config.to_json()) == config


def test_from_dict_rejects_unknown_fields_and_bad_json():
    with pytest.raises(ValueError, match="unknown LAMConfig field.*'latent_size'"):
        LAMConfig.from_dict({"latent_size": 3})
    with pytest.raises(ValueError, match="does not parse"):
        LAMConfig.from_json("{not json")
