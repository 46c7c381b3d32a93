"""latent_gym.tracking beside metrics.jsonl: TensorBoard event files a tensorboard reader reads back, an
offline W&B run, and neither counted in a stage's fingerprint."""

import json

import pytest

from fakes import write_square_recording
from latent_gym.tracking import open_tracker, scalars
from latent_gym.training import TrainConfig, train


@pytest.fixture(scope="module")
def square_data(tmp_path_factory):
    """A tiny recorded dataset (the training tests' own, made here as this module sits beside the package)."""
    return str(write_square_recording(tmp_path_factory.mktemp("square") / "rec"))


TINY_LAM = {"paradigm": "lapo", "regularizer": "vae", "latent_dim": 4, "width": 8, "depth": 2}


def _config(data, out, **overrides):
    values = dict(data=data, out=str(out), steps=8, batch_size=8, val_every=4, save_every=0, log_every=2,
                  val_fraction=0.2, val_samples=16, progress=False)  # fmt: skip
    return TrainConfig(**{**values, **overrides})


def _metrics(out):
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_a_metrics_record_becomes_scalars_named_by_split():
    step, values = scalars({"split": "val", "step": 4, "loss": 0.5, "ssim": float("nan"), "note": "x", "ok": True})
    assert (step, values) == (4, {"val/loss": 0.5})


def test_train_lam_writes_tensorboard_events_that_tensorboard_reads(square_data, tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(_config(square_data, tmp_path / "run", log="tensorboard"), TINY_LAM)
    records = _metrics(tmp_path / "run")
    events = EventAccumulator(str(tmp_path / "run" / "tensorboard"))
    events.Reload()
    train_losses = [(r["step"], r["loss"]) for r in records if r["split"] == "train"]
    logged = [(event.step, event.value) for event in events.Scalars("train/loss")]
    assert [step for step, _ in logged] == [step for step, _ in train_losses]
    assert [value for _, value in logged] == pytest.approx([value for _, value in train_losses], rel=1e-6)
    assert "val/loss" in events.Tags()["scalars"]


def test_the_trackers_folders_are_not_part_of_a_fingerprint(tmp_path):
    from latent_gym.study.fingerprints import output_fingerprint

    (tmp_path / "model.safetensors").write_bytes(b"w")
    before = output_fingerprint(tmp_path)
    (tmp_path / "tensorboard").mkdir()
    (tmp_path / "tensorboard" / "events.out.tfevents.1").write_bytes(b"e")
    (tmp_path / "wandb").mkdir()
    (tmp_path / "wandb" / "run.wandb").write_bytes(b"r")
    assert output_fingerprint(tmp_path) == before


def test_an_offline_wandb_run_is_written_into_the_output_folder(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_SILENT", "true")
    tracker = open_tracker("wandb", tmp_path / "run", name="tiny", group="study", tags=("dap",), config={"steps": 2})
    tracker.log({"split": "train", "step": 1, "loss": 1.0})
    tracker.log({"split": "train", "step": 2, "loss": 0.5})
    tracker.close()
    runs = list((tmp_path / "run" / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and list(runs[0].glob("*.wandb"))


def test_an_unknown_tracker_is_named():
    with pytest.raises(ValueError, match=r"log must be one of \['none', 'tensorboard', 'wandb'\], got 'mlflow'"):
        TrainConfig(out="x", log="mlflow")


def test_an_orchestrator_names_groups_and_tags_the_runs_opened_inside(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    from latent_gym.tracking import labelled_runs

    monkeypatch.setenv("WANDB_SILENT", "true")
    with labelled_runs(name="lam lapo d32", group="study-x", tags=("lam",)):
        tracker = open_tracker("wandb", tmp_path / "run", name="ignored")
    assert (tracker.run.name, tracker.run.group, tuple(tracker.run.tags)) == ("lam lapo d32", "study-x", ("lam",))
    tracker.close()
