"""Fingerprints: the bytes a stage made, stored when it is done; rows of two generations are not pooled."""

import json
import os

import pytest

from latent_gym.study.cache import STAGES_DIR
from latent_gym.study.fingerprints import RUN_FILES, combined, output_fingerprint, stage_fingerprint
from latent_gym.study.table import GenerationError, by_configuration, cell_rows


def test_the_fingerprint_follows_the_content_not_the_run_files(tmp_path):
    folder = tmp_path / "out"
    (folder / "sub").mkdir(parents=True)
    (folder / "model.safetensors").write_bytes(b"weights")
    (folder / "sub" / "episode.hdf5").write_bytes(b"frames")
    first = output_fingerprint(folder)
    for name in RUN_FILES:  # a curve or a timing written later changes nothing
        (folder / name).write_text("12.5 s")
    assert output_fingerprint(folder) == first
    (folder / "sub" / "episode.hdf5").write_bytes(b"frameS")
    assert output_fingerprint(folder) != first
    os.symlink("../elsewhere/a", folder / "link")  # a link counts by its target, never followed
    linked = output_fingerprint(folder)
    (folder / "link").unlink()
    os.symlink("../elsewhere/b", folder / "link")
    assert output_fingerprint(folder) != linked


def test_a_stage_record_without_a_fingerprint_gets_one_from_its_output(tmp_path):
    (tmp_path / "output").mkdir()
    (tmp_path / "output" / "x.npy").write_bytes(b"1")
    assert stage_fingerprint({"state": "done"}, tmp_path / "output") == output_fingerprint(tmp_path / "output")
    assert stage_fingerprint({"state": "done", "fingerprint": "abc"}, tmp_path / "output") == "abc"
    assert stage_fingerprint({"state": "failed"}, tmp_path / "output") is None
    assert combined(["b", "a"]) == combined(["a", "b"]) and combined(["a", None]) is None


def test_done_stages_record_their_fingerprint_and_cells_name_theirs(micro_whole):
    records = [json.loads(path.read_text()) for path in (micro_whole / STAGES_DIR).glob("*/*/stage.json")]
    assert records and all(len(record["fingerprint"]) == 16 for record in records)
    rows = cell_rows(micro_whole)
    with_lam = [row for row in rows if row["strategy"] != "scratch"]
    assert len({row["data_fingerprint"] for row in rows}) == 1  # one collection serves every cell
    assert all(row["lam_fingerprint"] and row["annotation_fingerprint"] for row in with_lam)
    assert all(row["lam_fingerprint"] is None for row in rows if row["strategy"] == "scratch")


def test_seeds_of_two_generations_are_not_pooled(micro_whole):
    rows = [row for row in cell_rows(micro_whole) if row["strategy"] == "dap"]
    other = {**rows[0], "cell": rows[0]["cell"].replace(".s0", ".s1"), "seed": 1, "lam_fingerprint": "0" * 16}
    assert len(by_configuration([rows[0], {**other, "lam_fingerprint": rows[0]["lam_fingerprint"]}])) == 1
    with pytest.raises(GenerationError, match=r"2 generations.*lam 0000000000000000"):
        by_configuration([rows[0], other])


def test_a_tracked_study_writes_event_files_and_keeps_its_keys_and_fingerprints(tmp_path, micro_whole):
    pytest.importorskip("tensorboard")
    from fakes.study import micro_spec, quiet
    from latent_gym.study import run_study

    result = run_study(micro_spec(), tmp_path / "tracked", threads=1, log=quiet, report=False, tracking="tensorboard")
    assert result.ok
    for kind in ("lam", "pretrain", "policy"):
        outputs = list((tmp_path / "tracked" / STAGES_DIR / kind).glob("*/output"))
        assert outputs and all(list(out.rglob("tensorboard/events.out.tfevents.*")) for out in outputs)
    # the same keys as the untracked run, and the same LAM bytes: the tracker's files are run files
    tracked = {row["cell"]: row["lam_fingerprint"] for row in cell_rows(tmp_path / "tracked")}
    assert tracked == {row["cell"]: row["lam_fingerprint"] for row in cell_rows(micro_whole)}
