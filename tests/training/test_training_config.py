import pytest

from latent_gym.training.config import TrainConfig, changed_fields


def test_defaults_validate_and_round_trip_through_a_dict():
    config = TrainConfig(out="runs/x", data="data/x", offsets=[1, 3], steps=5)
    again = TrainConfig.from_dict(config.to_dict())
    assert again == config
    assert again.offsets == (1, 3)


@pytest.mark.parametrize(
    "field, value",
    [
        ("steps", 0),
        ("batch_size", -4),
        ("lr", 0.0),
        ("lr", float("nan")),
        ("weight_decay", -1.0),
        ("offsets", ()),
        ("offsets", (0, 1)),
        ("offsets", (2, 2)),
        ("val_fraction", 1.0),
        ("lr_schedule", "linear"),
        ("device", "tpu"),
        ("val_every", -1),
        ("betas", (0.9, 1.5)),
        ("max_minutes", float("inf")),
    ],
)
def test_bad_values_raise_an_error_quoting_the_field_and_value(field, value):
    with pytest.raises(ValueError) as error:
        TrainConfig(out="runs/x", **{field: value})
    assert field in str(error.value)
    assert repr(value) in str(error.value)


def test_missing_output_folder_is_an_error():
    with pytest.raises(ValueError, match="out"):
        TrainConfig()


def test_unknown_fields_are_rejected_by_name():
    with pytest.raises(ValueError, match="learning_rate"):
        TrainConfig.from_dict({"out": "x", "learning_rate": 1e-3})


def test_changed_fields_ignores_what_a_resume_may_change():
    saved = TrainConfig(out="a", steps=10, lr=1e-3)
    assert changed_fields(saved, TrainConfig(out="b", steps=50, lr=1e-3, num_workers=2)) == {}
    assert changed_fields(saved, TrainConfig(out="a", steps=10, lr=2e-3)) == {"lr": (1e-3, 2e-3)}
