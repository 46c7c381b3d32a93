"""benchmarks/integration_strategies.py: its study specs, its cell records and tables, and a tiny
run on the fake pixel env that a SIGTERM stops and the rerun resumes."""

import json
import shutil
import signal
from pathlib import Path

import pytest

from fakes.scripts import load_script

ROOT = Path(__file__).parents[2]
BENCHMARK = ROOT / "benchmarks" / "integration_strategies.py"
COMMITTED = ROOT / "benchmarks" / "results"


@pytest.fixture(scope="module")
def benchmark():
    return load_script(BENCHMARK, "integration_benchmark")


def tiny_args(benchmark, tmp_path: Path, **changes):
    """Budgets for seconds, not results: 16 px, a few episodes and steps, one sub-env in this process."""
    values = {
        "work_dir": tmp_path / "work", "results_dir": tmp_path / "results", "name": "tiny", "families": ("fake",),
        "data": benchmark.DataArgs(episodes=4, demos=2, probe=2, image_size=16),
        "train": benchmark.TrainArgs(lam_steps=3, pretrain_steps=3, steps=3, batch_size=8),
        "eval": benchmark.EvalArgs(episodes=2, num_envs=1, vectorization_mode="sync", videos=0), "threads": 1,
    }  # fmt: skip
    return benchmark.Args(**{**values, **changes})


@pytest.fixture
def fake_family(benchmark, monkeypatch):
    family = benchmark.Family("fake", ("fakes.envs:FakePixels-v0",), chunk_size=2, action_steps=1)
    monkeypatch.setitem(benchmark.FAMILIES, "fake", family)
    return family


def test_a_familys_spec_crosses_the_registry_strategies_with_seeds_and_shifts(benchmark):
    from latent_gym.policies.strategies import STRATEGIES, Strategy
    from latent_gym.study import build_plan

    toy = Strategy("toy", "TOY", None, "action", (), ("act",), "a strategy the benchmark was never told about")
    STRATEGIES.add(toy.name, toy)
    try:
        args = benchmark.Args(seeds=(0, 1))
        (upper_spec, upper_root, upper), (spec, root, _) = benchmark.family_studies(benchmark.FAMILIES["franka"], args)
        plan = build_plan(spec)
        strategies = STRATEGIES.names()
    finally:
        STRATEGIES.unregister(toy.name)
    assert upper and upper_root == Path("runs/bench_is/franka-upper") and root == Path("runs/bench_is/franka")
    assert "toy" in strategies and {(cell.strategy, cell.random_shift, cell.seed) for cell in plan.cells} == {
        (name, shift, seed) for name in strategies for shift in (4, 0) for seed in (0, 1)
    }
    assert sum(stage.kind == "lam" for stage in plan.stages.values()) == 1  # one LAM per family
    for cell in plan.cells:
        chain = benchmark.training_stages(plan, cell)
        assert {stage.config["stage"]["random_shift"] for stage in chain} == {cell.random_shift}
        assert cell.id.endswith(f".shift0.s{cell.seed}") == (cell.random_shift == 0)
    # The upper bound: scratch on as many labelled demos as there are action-free episodes.
    assert upper_spec.collect.demos == spec.collect.videos == 200 and spec.collect.demos == 10
    assert {cell.strategy for cell in build_plan(upper_spec).cells} == {"scratch"}
    only = benchmark.family_studies(benchmark.FAMILIES["aloha"], benchmark.Args(strategies=("jap",), random_shift=(0,)))
    assert [(root.name, [cell.id for cell in build_plan(spec).cells]) for spec, root, _ in only] == [
        ("aloha", ["lapo.vae(1e-07).d32.gated.raw.jap.shift0.s0"])
    ]


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        ("integration_strategies", {}),
        ("integration_strategies_long", {"steps": 6000}),
        ("integration_strategies_proprio", {"proprio": True}),
    ],
)
def test_the_committed_tables_are_what_their_committed_records_render(benchmark, tmp_path, name, changes):
    cells = f"{name}_cells"
    shutil.copytree(COMMITTED / cells, tmp_path / cells)
    train = benchmark.TrainArgs(lam_steps=1000, pretrain_steps=2000, steps=changes.pop("steps", 2000))
    args = benchmark.Args(report_only=True, results_dir=tmp_path, name=name, train=train, **changes)
    assert benchmark.main(args) == 0
    assert (tmp_path / f"{name}.md").read_text() == (COMMITTED / f"{name}.md").read_text()


def legacy_record(settings: dict, successes: list[bool]) -> dict:
    """A schema-1 record, as the benchmark wrote them before it ran through the study runner (with
    eval_info.json documents of the layout before LeRobot's: ``per_episode`` and ``aggregated``)."""
    episodes = [
        {
            "episode_ix": i,
            "seed": 1_000_000 + i,
            "success": s,
            "sum_reward": 1.0,
            "max_reward": 0.5,
            "length": 50,
            "instruction": "",
        }
        for i, s in enumerate(successes)
    ]
    aggregated = {"env_steps_per_s": 100.0, "eval_s": 0.5 * len(successes)}  # 50 steps per episode in 0.5 s
    info = {"env_id": "latent_gym/AlohaPressStapler-v0", "label": "default", "per_episode": episodes, "aggregated": aggregated}
    return {"settings": settings, "eval": {"AlohaPressStapler": info}, "samples_per_s": 900.0}


def test_records_of_both_schemas_render_and_rows_never_pool_two_generations(benchmark, tmp_path):
    args = benchmark.Args(results_dir=tmp_path, name="mixed", report_only=True)
    old = {key: value for key, value in benchmark.settings(args).items() if key not in ("expert_style", "batch_size", "proprio")}
    seeds = tmp_path / "mixed_cells" / "aloha"
    for seed, stem, successes in ((0, "jap", [True, False]), (1, "jap", [True, True]), (0, "jap-noshift", [False, False])):
        (seeds / f"seed{seed}").mkdir(parents=True, exist_ok=True)
        (seeds / f"seed{seed}" / f"{stem}.json").write_text(json.dumps(legacy_record({**old, "random_shift": 4}, successes)))
    (seeds / "seed2").mkdir()
    (seeds / "seed2" / "jap.json").write_text(json.dumps(legacy_record({**old, "random_shift": 4, "steps": 1}, [True])))
    result = benchmark.TaskResult("latent_gym/AlohaPressStapler-v0", (False, False, True, True), 150.0)
    fingerprints = {"data_fingerprint": "a" * 16, "lam_fingerprint": "b" * 16, "annotation_fingerprint": "c" * 16}
    identity = {"study": "aloha", "cell": "lapo.jap.s1", "stages": {"lam": "d" * 16}, **fingerprints}
    new = benchmark.CellRecord(
        "aloha", "jap", 1, 4, benchmark.settings(args), (("final", 6000),), 800.0, {"AlohaPressStapler": result},
        identity, "a test machine", "abc1234",
    )  # fmt: skip
    path = benchmark.record_path(args, new)
    path.write_text(json.dumps(new.to_json()))
    assert benchmark.CellRecord.from_json(json.loads(path.read_text())) == new
    records = benchmark.read_records(args)
    # Seed 1's new record replaces its schema-1 one; seed 2's was made with other settings.
    assert sorted((r.seed, r.random_shift, r.schema) for r in records) == [(0, 0, 1), (0, 4, 1), (1, 4, 2)]
    assert {r.eval["AlohaPressStapler"].env_steps_per_s for r in records if r.schema == 1} == {100.0}
    rows = {(row["label"], row["random_shift"]): row for row in benchmark.table_rows(records)}
    assert set(rows) == {("JAP [schema 1]", 4), ("JAP [aaaaaa/bbbbbb/cccccc]", 4), ("JAP", 0)}
    assert rows[("JAP [schema 1]", 4)]["seeds"] == [0] and rows[("JAP [schema 1]", 4)]["success"] == 0.5
    assert rows[("JAP [aaaaaa/bbbbbb/cccccc]", 4)]["stage_steps"] == [["final", 6000]]
    text = benchmark.write_report(args, {})
    assert "| aloha | AlohaPressStapler | JAP | none (paper) | 0% |" in text
    assert (
        "2 of the 3 cells are schema-1 records" in text
        and "rows never pool two generations" in text
        and "Machine: a test machine; x86_64, 2 CPU cores" in text
    )
    assert "--families aloha --seeds 0 --strategies jap --random-shift 0" in text
    assert "--families aloha --seeds 0 1 --strategies jap --random-shift 4" in text


def test_a_stopped_run_exits_with_one_line_and_the_rerun_reuses_what_finished(
    benchmark, fake_family, tmp_path, monkeypatch, capsys
):
    import latent_gym.training.trainer as lam_trainer
    from fakes.signals import signal_at_call
    from fakes.study import StageCalls
    from latent_gym.stops import run_until_stopped

    args = tiny_args(benchmark, tmp_path, strategies=("dap", "upper"), random_shift=(0,))
    cells = tmp_path / "results" / "tiny_cells" / "fake" / "seed0"
    # Upper's study runs first and finishes; the stop comes in the family's LAM training.
    with pytest.MonkeyPatch.context() as stop:
        signal_at_call(stop, lam_trainer, "optimizer_step", 2, signal.SIGTERM)
        assert run_until_stopped("integration_strategies.py", lambda: benchmark.main(args)) == 143
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == (
        "integration_strategies.py: LAM training at step 2 of 3 stopped by SIGTERM "
        "(its checkpoint is kept; rerun the same command to resume)"
    )
    assert sorted(path.name for path in cells.iterdir()) == ["upper.shift0.json"]  # exported before the stop

    calls = StageCalls(monkeypatch)
    assert run_until_stopped("integration_strategies.py", lambda: benchmark.main(args)) == 0
    # Collections and the upper bound are reused, the LAM resumes, the rest runs once.
    assert calls.counts == {"lam": 1, "score": 1, "annotate": 1, "pretrain": 1, "policy": 1, "eval": 1}
    lam_log = next((tmp_path / "work" / "fake" / "stages" / "lam").glob("*/log.txt")).read_text()
    assert lam_log.count("--- attempt") == 2
    state = json.loads(next((tmp_path / "work" / "fake" / "stages" / "lam").glob("*/output/trainer_state.json")).read_text())
    assert state["step"] == 3
    record = json.loads((cells / "dap.shift0.json").read_text())
    assert record["schema"] == 2 and record["strategy"] == "dap" and record["random_shift"] == 0
    assert record["stage_steps"] == [{"stage": "Stage II", "steps": 3}, {"stage": "final", "steps": 3}]
    assert [len(task["successes"]) for task in record["eval"].values()] == [2]
    identity = record["identity"]
    assert identity["study"] == "fake" and identity["stages"]["lam"] and len(identity["lam_fingerprint"]) == 16
    table = (tmp_path / "results" / "tiny.md").read_text()
    assert "| fake | FakePixels | DAP | none (paper) |" in table and "| fake | FakePixels | upper | none (paper) |" in table
    assert "--families fake --seeds 0 --strategies dap upper --random-shift 0 --name tiny --data.episodes 4" in table
