"""Studies over recordings of one's own (``[data]``) and proxy-only studies (no ``[tasks]``): the docs'
worked example run as written, data fingerprinted into the keys, one-line errors naming the key and
the path, and the stage keys of the shipped presets unchanged."""

import hashlib
import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from fakes.study import StageCalls, micro_spec, quiet
from latent_gym.cli import main
from latent_gym.study import SpecError, build_plan, cell_rows, load_spec, read_plan, run_study, spec_from_text
from latent_gym.study.fingerprints import combined, output_fingerprint

FIXTURE = Path(__file__).parents[1] / "fixtures" / "lerobot_v30_study"
DOCS = Path(__file__).parents[2] / "docs" / "study.md"

PROXY_ONLY = """
name = "proxy"
[data]
{data}
[axes]
regularizer = {{ vae = [1e-7] }}
latent_dim = [4]
strategy = ["dap", "lap"]
normalize_latents = [false, true]
seed = [0, 1]
[lam]
image_size = 32
width = 8
depth = 2
[lam_training]
steps = 2
batch_size = 4
val_every = 0
save_every = 0
[score]
batch_size = 16
"""


def proxy_only(**paths: str):
    return spec_from_text(PROXY_ONLY.format(data="\n".join(f"{kind} = {json.dumps(str(path))}" for kind, path in paths.items())))


@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> dict[str, Path]:
    """The study fixture imported as the docs do: six episodes as action-free videos, three others labelled."""
    from latent_gym.data.importing import ImportConfig, import_dataset

    root = tmp_path_factory.mktemp("imported")
    paths = {"videos": root / "videos", "probe": root / "probe"}
    for kind, episodes in (("videos", (0, 1, 2, 3, 4, 5)), ("probe", (6, 7, 8))):
        config = ImportConfig(
            str(FIXTURE), str(paths[kind]), "lerobot", episodes=episodes, no_actions=kind == "videos", show_progress=False
        )
        import_dataset(config)
    return paths


def copies(imported: dict[str, Path], folder: Path) -> dict[str, Path]:
    """Copies of the imports a test may change."""
    return {kind: Path(shutil.copytree(path, folder / kind)) for kind, path in imported.items()}


# ------------------------------------------------------------------------------ existing specs
@pytest.mark.parametrize(
    ("preset", "stages", "digest"),
    [("tiny", 22, "066d9952d9a9e98b"), ("cpu-small", 369, "fdcfcc6ff2f1f8b8"), ("paper", 1062, "214dd183c97bdf8c")],
)
def test_the_presets_keep_their_stage_keys(preset, stages, digest):
    # Recorded before [data] existed: a study resuming from its cache (runs/study-cpu-small) must
    # find every collect, lam, policy and eval stage under the key it was stored with.
    plan = build_plan(load_spec(preset))
    document = {"stages": sorted(plan.stages), "cells": {cell.id: cell.stages for cell in plan.cells}}
    assert len(plan.stages) == stages
    assert hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()[:16] == digest


# ---------------------------------------------------------------------------- the docs' example
def worked_example() -> tuple[list[str], str, str]:
    """The worked example of docs/study.md: its command lines, its spec and the output it shows."""
    text = DOCS.read_text()
    section = text[text.index("### Worked example") :]
    section = section[: section.index("\n## ")]
    blocks = re.findall(r"```(\w*)\n(.*?)```", section, re.S)
    commands = [line for line in dict(blocks)["bash"].splitlines() if line.startswith("latent-gym ")]
    return commands, dict(blocks)["toml"], section


def test_the_docs_proxy_only_example_runs_as_written(tmp_path, monkeypatch, capsys):
    commands, spec, section = worked_example()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tests" / "fixtures").mkdir(parents=True)
    (tmp_path / "tests" / "fixtures" / FIXTURE.name).symlink_to(FIXTURE)
    (tmp_path / "proxy-study.toml").write_text(spec)
    for command in commands:
        capsys.readouterr()
        assert main(shlex.split(command)[1:]) == 0, command
    out = tmp_path / "runs" / "proxy-study"
    shown = capsys.readouterr().out.strip()  # what `study run` printed: the cells' states
    assert shown.startswith("runs/proxy-study: 4 cells: 4 done") and shown in section

    plan = read_plan(out)
    kinds = [stage["kind"] for stage in plan["stages"].values()]
    assert sorted(set(kinds)) == ["external", "lam", "score"] and kinds.count("external") == 2
    assert all(cell["strategy"] is None and cell["seed"] is None for cell in plan["cells"])
    rows = cell_rows(out)
    assert len(rows) == 4 and all(row["done"] for row in rows)
    for row in rows:
        for column in ("linear_probe", "mlp_probe", "ssim_gain", "mse_gain", "composite"):
            assert row[column] == row[column], (row["cell"], column)  # not NaN
    # The rows name the bytes of both recordings they read.
    recordings = [output_fingerprint(tmp_path / "data" / name) for name in ("square-videos", "square-probe")]
    assert len(set(recordings)) == 2 and {row["data_fingerprint"] for row in rows} == {combined(recordings)}
    report = (out / "report.md").read_text()
    for text in ("A proxy-only study (no [tasks])", "What a proxy-only study cannot answer", "## LAM designs",
                 "## Proxy vs proxy", "### d_z=4, gated head", "## Strengths the composite picks", "## Cost"):  # fmt: skip
        assert text in report, text
    assert "## Q1" not in report and "## Cells" not in report
    assert (out / "figures" / "proxy_vs_proxy.png").is_file()


# ------------------------------------------------------------------------------- fingerprints
def test_changed_data_gets_new_keys_and_nothing_stale_is_reused(imported, tmp_path, monkeypatch):
    data = copies(imported, tmp_path)
    out = tmp_path / "study"
    spec = proxy_only(videos=data["videos"], probe=data["probe"], demos=data["probe"])
    before = build_plan(spec)
    # Strategies, normalization and seeds are ignored: one cell, one LAM, no policy; the demos go unread.
    assert [cell.id for cell in before.cells] == ["lapo.vae(1e-07).d4.gated"]
    assert sorted(stage.name.split()[0] for stage in before.stages.values()) == ["data", "data", "lam", "score"]
    assert run_study(spec, out, threads=1, log=quiet).ok
    fingerprint = cell_rows(out)[0]["data_fingerprint"]
    report = (out / "report.md").read_text()
    assert f"demos `{data['probe']}` given but unused" in report and "seed axes are ignored" in report

    calls = StageCalls(monkeypatch)
    assert run_study(proxy_only(videos=data["videos"], probe=data["probe"]), out, threads=1, log=quiet, report=False).ok
    assert calls.total == 0  # the same bytes: every stage found under its key

    shutil.rmtree(sorted((data["videos"] / "episodes").iterdir())[-1])  # one video episode fewer
    spec = proxy_only(videos=data["videos"], probe=data["probe"])
    after = build_plan(spec)
    changed = {before.stages[key].kind for key in set(before.stages) - set(after.stages)}
    assert changed == {"external", "lam", "score"}  # the videos' stage and all that reads it
    calls = StageCalls(monkeypatch)
    assert run_study(spec, out, threads=1, log=quiet).ok
    assert calls.counts == {"external": 1, "lam": 1, "score": 1}
    assert cell_rows(out)[0]["data_fingerprint"] not in (None, fingerprint)


def test_data_changed_after_planning_fails_its_stage_with_the_reason(imported, tmp_path):
    from latent_gym.study.cache import execute
    from latent_gym.study.external_data import run_external

    data = copies(imported, tmp_path)
    plan = build_plan(proxy_only(videos=data["videos"], probe=data["probe"]))
    stage = next(stage for stage in plan.stages.values() if stage.config.get("kind") == "videos")
    shutil.rmtree(sorted((data["videos"] / "episodes").iterdir())[0])
    record = execute(tmp_path / "study", stage, run_external, {})
    assert record["state"] == "failed"
    assert f"[data] videos: {data['videos']} changed since the plan was made" in record["error"]
    assert not (tmp_path / "study" / "stages" / "external" / stage.key / "output").exists()


# --------------------------------------------------------------------------- with [tasks]
def test_a_study_with_tasks_reads_its_data_in_place_of_the_collections(tmp_path):
    from latent_gym.data import CollectConfig, collect

    videos = tmp_path / "videos"
    collect(CollectConfig(env_id="fakes.envs:FakePixels-v0", episodes=4, image_size=16, seed=500, strip_actions=True,
                          out=str(videos), show_progress=False))  # fmt: skip
    spec = micro_spec(extra=f"\n[data]\nvideos = {json.dumps(str(videos))}\n")
    plan, collected = build_plan(spec), build_plan(micro_spec())
    names = [stage.name for stage in plan.stages.values()]
    assert f"data videos {videos}" in names and not [name for name in names if name.startswith("collect videos")]
    lam = next(stage for stage in plan.stages.values() if stage.kind == "lam")
    assert plan.stages[lam.inputs["videos"]].kind == "external"
    # What reads no videos keeps its key: the demos and probe collections, the scratch policy and its evaluation.
    scratch, collected_scratch = (next(c for c in p.cells if c.strategy == "scratch").stages for p in (plan, collected))
    assert scratch == {**collected_scratch, "videos_data": scratch["videos_data"]}

    out = tmp_path / "study"
    assert run_study(spec, out, threads=1, log=quiet).ok
    rows = cell_rows(out)
    assert all(row["done"] and row["success"] == row["success"] for row in rows)
    assert len({row["data_fingerprint"] for row in rows}) == 1 and rows[0]["data_fingerprint"] is not None
    report = (out / "report.md").read_text()
    assert f"2 demos and 4 probe episodes per task at 16 px; videos from `{videos}` (4 episodes" in report


# ---------------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"videos": "missing", "probe": "probe"}, "[data] videos: no recording at '{missing}': the path does not exist"),
        ({"videos": "empty", "probe": "probe"}, "[data] videos: '{empty}' is not a recording (no episodes/ folder"),
        ({"videos": "videos", "probe": "videos"}, "[data] probe: '{videos}' holds 6 action-free episode(s) of 6; probe must be labelled"),
        ({"videos": "probe", "probe": "probe"}, "[data] probe: '{probe}' is also [data] videos"),
        ({"videos": "videos"}, "[data]: a proxy-only study (no [tasks]) has nothing to collect on: it needs videos and probe recordings, missing probe"),
        ({"videos": "videos", "vidoes": "videos"}, "[data]: unknown key(s) ['vidoes']; known: videos, demos, probe"),
    ],
)  # fmt: skip
def test_bad_data_is_named_with_its_key_and_path(imported, tmp_path, data, message):
    (tmp_path / "empty").mkdir()
    where = {"missing": tmp_path / "missing", "empty": tmp_path / "empty", **imported}
    with pytest.raises(SpecError) as error:
        proxy_only(**{kind: where[name] for kind, name in data.items()})
    assert str(error.value).startswith(message.format(**{name: str(path) for name, path in where.items()}))


@pytest.mark.parametrize(
    ("tasks", "message"),
    [
        ("[tasks]\nenvs = []", "[tasks] envs: must list at least one env id, got [] (leave [tasks] out for a proxy-only study)"),
        ('[tasks]\nenvs = ["latent_gym/NoSuchTask-v0"]', "[tasks] envs: 'latent_gym/NoSuchTask-v0' is not a registered env id"),
    ],
)
def test_tasks_name_registered_ids_or_are_left_out(imported, tasks, message):
    with pytest.raises(SpecError) as error:
        spec_from_text(PROXY_ONLY.format(data=f"videos = {json.dumps(str(imported['videos']))}") + tasks)
    assert str(error.value).startswith(message)


def test_demos_must_act_like_the_tasks(imported):
    spec = (
        PROXY_ONLY.format(data=f"demos = {json.dumps(str(imported['probe']))}")
        + '[tasks]\nenvs = ["latent_gym/FrankaLiftCube-v0"]'
    )
    with pytest.raises(SpecError) as error:
        spec_from_text(spec)
    assert str(error.value) == (
        f"[data] demos: '{imported['probe']}' holds 2-d actions but latent_gym/FrankaLiftCube-v0 takes actions of shape (7,): "
        "the policies learn from the demos and act in the tasks"
    )


def test_the_command_prints_one_line_and_writes_nothing(imported, tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(PROXY_ONLY.format(data=f'videos = {json.dumps(str(imported["videos"]))}\nprobe = "{tmp_path}/nope"'))
    assert main(["study", "run", str(spec), "--out", str(tmp_path / "out"), "--dry-run"]) == 2
    assert main(["study", "run", str(spec), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"latent-gym study: error: [data] probe: no recording at '{tmp_path}/nope': the path does not exist"] * 2
    assert not (tmp_path / "out").exists()
