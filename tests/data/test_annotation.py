"""Stage II labelling: ``annotate`` writes z_t = IDM(o_t, o_t+1) per episode; the reader joins them with the frames."""

import hashlib
import json
import os
import shutil

import numpy as np
import pytest

from fakes import record_fake_episodes, tiny_config
from latent_gym.data import AnnotateConfig, annotate, load_annotated_episodes, load_episodes, read_annotation
from latent_gym.data.minari_io import read_episode_record, recorded_episode_dirs


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    """Four action-free fake-env episodes (seeds 0..3, 3 to 8 steps, 16x16)."""
    return record_fake_episodes(tmp_path_factory.mktemp("videos") / "rec", range(4), strip_actions=True, image_size=16)


def _save_lam(directory, shift=0.0):
    """A tiny untrained LAM; ``shift`` changes its weights, not its config."""
    import torch

    from latent_gym.lam import build, save

    model = build(tiny_config())
    with torch.no_grad():
        next(model.parameters()).add_(shift)
    return save(model, directory)


@pytest.fixture(scope="module")
def lam_dir(tmp_path_factory):
    return _save_lam(tmp_path_factory.mktemp("lam") / "lam")


def _config(lam_dir, data, out, **overrides):
    return AnnotateConfig(lam=str(lam_dir), data=str(data), out=str(out), show_progress=False, **overrides)


@pytest.fixture(scope="module")
def annotated(videos, lam_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("annotation") / "out"
    result = annotate(_config(lam_dir, videos, out, batch_size=3))
    assert (result.labelled, result.skipped) == (4, 0)
    return out


def test_latents_are_the_idm_of_every_frame_pair(videos, lam_dir, annotated):
    from latent_gym.lam import load

    lam = load(lam_dir)
    episodes = load_annotated_episodes(annotated)
    recorded = load_episodes(videos)
    records = [read_episode_record(d) for d in recorded_episode_dirs(videos)]
    assert len(episodes) == 4 and [e.seed for e in episodes] == [0, 1, 2, 3]
    for episode, frames, record in zip(episodes, recorded, records):
        np.testing.assert_array_equal(episode.pixels, frames["pixels"])
        assert episode.latents.dtype == np.float32 and episode.latents.shape == (len(frames["pixels"]) - 1, 4)
        np.testing.assert_allclose(episode.latents, lam.encode(frames["pixels"][:-1], frames["pixels"][1:]), atol=1e-6)
        assert (episode.task_id, episode.instruction) == (record["task_id"], record["instruction"])
        assert not hasattr(episode, "actions")


def test_the_header_names_the_source_and_the_lam(videos, lam_dir, annotated):
    header = json.loads((annotated / "annotation.json").read_text())
    assert header == read_annotation(annotated)
    assert (header["format"], header["version"], header["episodes"]) == ("latent_gym.annotation", 1, 4)
    assert header["source"] == str(videos.resolve())
    config = json.loads((lam_dir / "config.json").read_text())["config"]
    assert header["lam"] == {
        "path": str(lam_dir.resolve()),
        "config_hash": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest(),
        "weights_sha256": hashlib.sha256((lam_dir / "model.safetensors").read_bytes()).hexdigest(),
        "latent_dim": 4,
        "paradigm": config["paradigm"],
        "regularizer": config["regularizer"],
    }
    names = sorted(p.name for p in (annotated / "latents").iterdir())
    assert names == [f"{d.name}.npy" for d in recorded_episode_dirs(videos)]


def test_resume_labels_only_the_missing_episode(videos, lam_dir, annotated, tmp_path):
    out = shutil.copytree(annotated, tmp_path / "out")
    files = sorted((out / "latents").iterdir())
    before = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in files}
    files[1].unlink()
    with pytest.raises(ValueError, match=rf"episode {files[1].stem} .* has no latents .* run `latent-gym annotate .* --resume`"):
        load_annotated_episodes(out)
    with pytest.raises(FileExistsError, match="pass --resume to continue an annotation or choose a new folder"):
        annotate(_config(lam_dir, videos, out))
    result = annotate(_config(lam_dir, videos, out, resume=True))
    assert (result.labelled, result.skipped) == (1, 3)
    after = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in sorted((out / "latents").iterdir())}
    assert after.keys() == before.keys()
    for name, (mtime, content) in after.items():
        assert content == before[name][1]
        assert (mtime == before[name][0]) == (name != files[1].name)  # only the deleted one was written again


def test_resume_refuses_another_lam_or_recording(videos, lam_dir, annotated, tmp_path):
    out = shutil.copytree(annotated, tmp_path / "out")
    other_lam = _save_lam(tmp_path / "other_lam", shift=1.0)
    with pytest.raises(ValueError, match=r"cannot resume .*other inputs \(LAM weights_sha256: '[0-9a-f]+' vs '[0-9a-f]+'\)"):
        annotate(_config(other_lam, videos, out, resume=True))
    other_videos = shutil.copytree(videos, tmp_path / "other_videos")
    with pytest.raises(ValueError, match=rf"other inputs \(source: '{videos.resolve()}' vs '{other_videos.resolve()}'\)"):
        annotate(_config(lam_dir, other_videos, out, resume=True))
    assert sorted(os.listdir(out / "latents")) == sorted(os.listdir(annotated / "latents"))


def test_labelled_data_is_refused_before_anything_is_written(lam_dir, tmp_path):
    demos = record_fake_episodes(tmp_path / "demos", [0], image_size=16)
    with pytest.raises(ValueError, match=f"--data {demos} holds action-labelled episodes; .* --strip-actions"):
        annotate(_config(lam_dir, demos, tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_a_run_that_fails_before_its_first_episode_leaves_no_output(videos, lam_dir, tmp_path, monkeypatch):
    broken = shutil.copytree(lam_dir, tmp_path / "broken")
    (broken / "model.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(ValueError, match="corrupt or not a safetensors file"):
        annotate(_config(broken, videos, tmp_path / "out"))
    assert not (tmp_path / "out").exists()

    import latent_gym.scoring

    def fail(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(latent_gym.scoring, "score_transitions", fail)
    (tmp_path / "empty").mkdir()
    with pytest.raises(KeyboardInterrupt):
        annotate(_config(lam_dir, videos, tmp_path / "empty"))
    assert os.listdir(tmp_path / "empty") == []  # a folder that was there and empty stays, empty


def test_an_interrupted_run_keeps_finished_episodes_and_resumes(videos, lam_dir, annotated, tmp_path, monkeypatch):
    import latent_gym.scoring

    original, calls = latent_gym.scoring.score_transitions, []

    def interrupt_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(latent_gym.scoring, "score_transitions", interrupt_third)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        annotate(_config(lam_dir, videos, out))
    assert len(os.listdir(out / "latents")) == 2  # no temporary file left behind
    monkeypatch.setattr(latent_gym.scoring, "score_transitions", original)
    assert annotate(_config(lam_dir, videos, out, resume=True)).labelled == 2
    for name in os.listdir(annotated / "latents"):
        np.testing.assert_array_equal(np.load(out / "latents" / name), np.load(annotated / "latents" / name))


def test_the_reader_checks_lengths_and_the_header(annotated, tmp_path):
    out = shutil.copytree(annotated, tmp_path / "out")
    first = sorted((out / "latents").iterdir())[0]
    np.save(first, np.load(first)[:-1])
    with pytest.raises(
        ValueError,
        match=rf"episode {first.stem} has \d+ transitions but its latents .* delete that file and run `latent-gym annotate",
    ):
        load_annotated_episodes(out)
    with pytest.raises(FileNotFoundError, match="no annotation at .*annotation.json not found"):
        read_annotation(tmp_path / "nowhere")
    (out / "annotation.json").write_text("{not json")
    with pytest.raises(ValueError, match="is not valid JSON"):
        read_annotation(out)
    (out / "annotation.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="is not a latent_gym annotation .*'something else'"):
        read_annotation(out)
    (out / "annotation.json").write_text(json.dumps({"format": "latent_gym.annotation", "version": 1, "episodes": 1}))
    with pytest.raises(ValueError, match="lacks source, lam"):
        read_annotation(out)


@pytest.mark.parametrize(
    "field, value",
    [("batch_size", 0), ("batch_size", True), ("lam", ""), ("device", "")],
)
def test_config_errors_quote_the_value(field, value):
    values = dict(lam="lam", data="data", out="out")
    with pytest.raises(ValueError, match=f"{field} must .* got {value!r}"):
        AnnotateConfig(**{**values, field: value})
