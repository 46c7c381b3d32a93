"""Studies whose ``[tasks]`` are third-party adapters (``latent_gym_third_party/`` ids): Meta-World's
scripted policy collects what ``[data]`` leaves out and the policies are evaluated on the id; an id
without a scripted expert needs every recording named in ``[data]``."""

import json
import sys
from pathlib import Path

import pytest

from fakes.study import micro_spec, quiet
from latent_gym.cli import main
from latent_gym.study import SpecError, build_plan, cell_rows, run_study
from latent_gym.study.cache import output_dir

REACH = "latent_gym_third_party/MetaWorld-reach-v3"
KITCHEN = "latent_gym_third_party/FrankaKitchen-v1"
STEPS = 8
"""Steps per episode, collected and evaluated (Meta-World's own limit is 500)."""


def third_party_spec(env_id: str, data: dict[str, Path], **replace: str):
    """The micro spec on ``env_id``, short episodes, ``data`` as its ``[data]`` table."""
    table = "".join(f"{kind} = {json.dumps(str(path))}\n" for kind, path in data.items())
    return micro_spec(
        extra=f"\n[data]\n{table}" if data else "",
        **{
            'envs = ["fakes.envs:FakePixels-v0"]': f"envs = [{json.dumps(env_id)}]",
            "image_size = 16": f"image_size = 16\nmax_steps = {STEPS}",
            'vectorization_mode = "sync"': f'vectorization_mode = "sync"\nenv_kwargs = {{ max_episode_steps = {STEPS} }}',
            **replace,
        },
    )


def record(env_id: str, out: Path, *flags: str) -> Path:
    """``latent-gym collect`` of 4 short episodes at 16 px, or a skip with the adapter's install message."""
    from latent_gym.envs.registration import make_env

    try:
        make_env(env_id, image_size=16).close()
    except ImportError as error:
        pytest.skip(str(error))
    argv = ["collect", "--env", env_id, "--episodes", "4", "--max-steps", str(STEPS), "--image-size", "16"]
    assert main([*argv, "--out", str(out), "--no-show-progress", *flags]) == 0
    return out


def test_a_meta_world_study_reads_its_videos_collects_the_rest_with_the_expert_and_evaluates(tmp_path):
    videos = record(REACH, tmp_path / "videos", "--strip-actions")
    spec = third_party_spec(
        REACH, {"videos": videos}, **{'strategy = ["scratch", "dap", "lap"]': 'strategy = ["scratch", "lap"]'}
    )
    plan = build_plan(spec)
    names = sorted(stage.name for stage in plan.stages.values() if stage.kind in ("external", "collect"))
    assert names == [f"collect demos {REACH}", f"collect probe {REACH}", f"data videos {videos}"]

    out = tmp_path / "study"
    assert run_study(spec, out, threads=1, log=quiet).ok
    rows = cell_rows(out)
    assert len(rows) == 2 and all(row["done"] and row["n_episodes"] == 2 and 0 <= row["success"] <= 1 for row in rows)
    lap = next(cell for cell in plan.cells if cell.strategy == "lap")
    evaluation = json.loads((output_dir(out, plan.stages[lap.stages["eval"]]) / "eval_info.json").read_text())
    (task,) = evaluation["latent_gym"]["per_task"]
    assert evaluation["per_task"][0]["task_group"] == REACH and task["instructions"] == ["reach-v3"] * 2

    # The study's policy evaluates on the id from the command line too, in spawned workers.
    policy, eval_out = output_dir(out, plan.stages[lap.stages["policy"]]), tmp_path / "eval"
    argv = ["eval-policy", "--policy", str(policy), "--env", REACH, "--episodes", "2", "--num-envs", "2", "--out", str(eval_out)]
    assert main([*argv, "--env-kwargs", json.dumps({"max_episode_steps": 4}), "--no-progress"]) == 0
    info = json.loads((eval_out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2 and info["latent_gym"]["per_task"][0]["lengths"] == [4, 4]


def test_an_id_without_an_expert_needs_every_recording_in_data(tmp_path):
    recordings = {kind: record(KITCHEN, tmp_path / kind, "--policy", "random") for kind in ("videos", "demos", "probe")}
    for data, missing in (({}, "videos, demos, probe"), ({"videos": recordings["videos"]}, "demos, probe")):
        with pytest.raises(SpecError) as error:
            third_party_spec(KITCHEN, data)
        assert str(error.value) == (
            f"[tasks] envs: {KITCHEN!r} has no scripted expert to collect {missing}; name recordings of them in [data] "
            "(latent-gym collect --policy random, or latent-gym import)"
        )
    plan = build_plan(third_party_spec(KITCHEN, recordings))
    assert not [stage for stage in plan.stages.values() if stage.kind == "collect"]
    assert sum(stage.kind == "eval" for stage in plan.stages.values()) == 3


def test_an_id_whose_suite_is_missing_is_named_when_the_spec_is_read(monkeypatch):
    monkeypatch.setitem(sys.modules, "metaworld", None)  # what `import metaworld` sees where it is absent
    with pytest.raises(SpecError) as error:
        third_party_spec(REACH, {})
    assert str(error.value).startswith(f"[tasks] envs: {REACH!r} cannot be made: metaworld is not importable")
    assert str(error.value).endswith("install it with `pip install metaworld==3.1.1`")
