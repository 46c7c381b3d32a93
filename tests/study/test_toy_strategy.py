"""A strategy added as one registry entry, touching no other file, is planned (sharing the Stage II
model it declares), trained, evaluated and reported."""

import csv
import json

import pytest

from fakes.study import micro_spec, quiet
from latent_gym.policies.strategies import STAGE_II, STRATEGIES, Strategy
from latent_gym.study import run_study
from latent_gym.study.cache import read_record

# LAP's head on the Stage II backbone alone: its latent head starts fresh.
TOY = Strategy(
    "toy-lap",
    "TOY-LAP",
    STAGE_II,
    "latent-action",
    ("backbone",),
    ("act",),
    "Stage II backbone, a new latent head and an action head on ẑ_t",
)


@pytest.fixture
def toy():
    STRATEGIES.add(TOY.name, TOY)
    yield TOY
    STRATEGIES.unregister(TOY.name)


def test_a_toy_strategy_is_planned_trained_evaluated_and_reported(tmp_path, toy):
    spec = micro_spec(**{'strategy = ["scratch", "dap", "lap"]': f'strategy = ["dap", "{toy.name}"]'})
    out = tmp_path / "toy"
    result = run_study(spec, out, threads=1, log=quiet)
    assert result.ok, result.stages

    plan = json.loads((out / "plan.json").read_text())
    cells = {cell["strategy"]: cell for cell in plan["cells"]}
    assert set(cells) == {"dap", toy.name}
    dap, mine = cells["dap"]["stages"], cells[toy.name]["stages"]
    # Both declare Stage II: one pretraining stage, trained once, serves both.
    assert mine["pretrain"] == dap["pretrain"] and mine["policy"] != dap["policy"]
    stages = plan["stages"]
    assert sum(stage["kind"] == "pretrain" for stage in stages.values()) == 1
    policy = stages[mine["policy"]]
    assert policy["config"]["strategy"] == toy.name and policy["inputs"]["pretrained"] == mine["pretrain"]
    for role in ("pretrain", "policy", "eval"):
        assert read_record(out, stages[mine[role]])["state"] == "done", role
    trained = json.loads((out / "stages" / "policy" / mine["policy"] / "output" / "config.json").read_text())
    assert trained["config"]["head"] == toy.head

    with open(out / "results.csv") as handle:
        row = next(row for row in csv.DictReader(handle) if row["strategy"] == toy.name)
    assert row["done"] == "True" and row["success"] != "" and row["n_episodes"] == "2"
    report = (out / "report.md").read_text()
    q3 = report[report.index("## Q3") : report.index("## Q4")]
    assert f"| {toy.label} |" in q3 and "| DAP |" in q3


def test_adding_a_strategy_keeps_the_other_cells_stage_keys(toy):
    from latent_gym.study import build_plan

    def keys(strategies: str) -> dict[str, dict[str, str]]:
        plan = build_plan(micro_spec(**{'strategy = ["scratch", "dap", "lap"]': f"strategy = {strategies}"}))
        return {cell.id: cell.stages for cell in plan.cells}

    before = keys('["scratch", "dap", "lap", "jap", "jap-dap", "jap-lap"]')
    after = keys(f'["scratch", "dap", "lap", "jap", "jap-dap", "jap-lap", "{toy.name}"]')
    assert {cell: after[cell] for cell in before} == before and len(after) == len(before) + 1
