"""Stand-ins for pretrained components warn once and are recorded where results are reported."""

import json
import warnings

import pytest

from fakes import tiny_config
from latent_gym.lam import FlowEstimator, LAMConfig, build, read_checkpoint_info, save
from latent_gym.lam.config import describe_components, stand_in_notes
from latent_gym.lam.deltas import StandInWarning, stand_ins


@pytest.fixture(autouse=True)
def fresh_announcements(monkeypatch):
    """Each test starts as a fresh process would: no stand-in announced yet."""
    monkeypatch.setattr(stand_ins, "_announced", set())


def stand_in_warnings(caught):
    return [str(warning.message) for warning in caught if issubclass(warning.category, StandInWarning)]


@pytest.mark.parametrize(
    ("settings", "names"),
    [
        (dict(paradigm="como"), ["random conv net", "DINOv2", "dinov2_weights="]),
        (dict(paradigm="cfd_ae", delta="dino"), ["random conv net", "DINOv2", "dinov2_weights="]),
        (dict(paradigm="laof"), ["OpenCV DIS", "RAFT", "raft_weights="]),
        (dict(paradigm="cfd_ae", delta="flow", flow_backend="farneback"), ["OpenCV Farneback", "RAFT", "raft_weights="]),
    ],
)
def test_a_stand_in_warns_once_naming_itself_and_the_real_one(settings, names):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build(tiny_config(**settings))
        build(tiny_config(**settings))
    messages = stand_in_warnings(caught)
    assert len(messages) == 1, messages
    assert all(name in messages[0] for name in names), messages[0]


def test_no_warning_without_a_stand_in():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build(tiny_config(paradigm="lapo"))
        build(tiny_config(paradigm="como", delta="rgb"))
    assert stand_in_warnings(caught) == []


def test_flow_estimator_on_its_own_announces_opencv_flow():
    with pytest.warns(StandInWarning, match="OpenCV DIS"):
        FlowEstimator("dis")


def test_resolved_components_say_what_auto_became():
    assert LAMConfig(paradigm="lapo").resolved_components() == {}
    assert LAMConfig(paradigm="como").resolved_components() == {"feature_encoder": "random_conv"}
    assert LAMConfig(paradigm="como", dinov2_weights="/w.pth").resolved_components() == {"feature_encoder": "dinov2"}
    assert LAMConfig(paradigm="como", delta="rgb").resolved_components() == {}
    assert LAMConfig(paradigm="laof").resolved_components() == {"flow_backend": "dis"}
    assert LAMConfig(paradigm="cfd_ae", delta="flow", flow_backend="raft", raft_weights="/r.pth").resolved_components() == {
        "flow_backend": "raft"
    }
    assert describe_components({"feature_encoder": "random_conv"}) == "feature_encoder=random_conv (stand-in for DINOv2)"
    assert describe_components({"feature_encoder": "dinov2"}) == "feature_encoder=dinov2"
    assert describe_components({}) == "none" and describe_components(None) == "n/a"
    assert LAMConfig(paradigm="laof", flow_backend="sea_raft", raft_model="sea_raft_m").resolved_components() == {
        "flow_backend": "sea_raft"
    }
    assert stand_in_notes({"feature_encoder": "random_conv", "flow_backend": "farneback"}) == [
        "random-conv for DINOv2",
        "Farneback flow for RAFT",
    ]
    assert stand_in_notes({"feature_encoder": "dinov2", "flow_backend": "sea_raft"}) == [] and stand_in_notes(None) == []


def test_the_checkpoint_records_the_resolved_components(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StandInWarning)
        save(build(tiny_config(paradigm="como")), tmp_path / "como")
        save(build(tiny_config(paradigm="laof")), tmp_path / "laof")
    assert read_checkpoint_info(tmp_path / "como")["resolved_components"] == {"feature_encoder": "random_conv"}
    document = json.loads((tmp_path / "laof" / "config.json").read_text())
    assert document["resolved_components"] == {"flow_backend": "dis"}
    assert document["config"]["flow_backend"] == "dis"
