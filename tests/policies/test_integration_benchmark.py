"""Subprocess smoke run of benchmarks/integration_strategies.py on tiny data: cells are recorded
beside the tables and a later run without the work dir skips them and rebuilds the table."""

import json
import subprocess
from pathlib import Path

from fakes.scripts import load_script, run_script

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "integration_strategies.py"
TINY = ["--families", "franka", "--strategies", "scratch", "upper", "--episodes", "2", "--demos", "1",
        "--image-size", "16", "--lam-steps", "2", "--steps", "2", "--pretrain-steps", "2", "--eval-episodes", "1",
        "--num-envs", "1", "--threads", "1", "--name", "tiny"]  # fmt: skip


def run_benchmark(work: Path, results: Path, *extra: str) -> subprocess.CompletedProcess:
    return run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--results-dir", str(results), *extra, timeout=900)


def table_rows(results: Path) -> list[tuple[str, str]]:
    lines = (results / "tiny.md").read_text().splitlines()
    return [(cells[2], cells[3]) for line in lines if (cells := [c.strip() for c in line.split("|")])[1:2] == ["franka"]]


def test_cells_are_recorded_and_a_run_without_the_work_dir_skips_them(tmp_path):
    results = tmp_path / "results"
    first = run_benchmark(tmp_path / "work", results)
    assert "[train] franka seed 0 scratch" in first.stdout and "[train] franka seed 0 upper" in first.stdout
    record = json.loads((results / "tiny_cells" / "franka" / "seed0" / "scratch.json").read_text())
    assert record["settings"]["steps"] == 2 and record["samples_per_s"] > 0
    assert set(record["eval"]) == {"FrankaLiftCube", "FrankaOpenDrawer"}
    assert all(len(info["per_episode"]) == 1 for info in record["eval"].values())
    expected = {(task, strategy) for task in ("FrankaLiftCube", "FrankaOpenDrawer") for strategy in ("scratch", "upper")}
    assert set(table_rows(results)) == expected
    (results / "tiny.md").unlink()
    again = run_benchmark(tmp_path / "gone", results)
    assert "[train]" not in again.stdout and "[collect]" not in again.stdout
    assert "0 cells to train, 2 recorded" in again.stdout and set(table_rows(results)) == expected
    # The table names the command that trains its cells, not the invocation that rebuilt it.
    command = "--families franka --seeds 0 --strategies scratch upper --name tiny --episodes 2 --demos 1 --image-size 16"
    assert command in (results / "tiny.md").read_text()
    # Records made with other settings are not this table's.
    run_benchmark(tmp_path / "gone", results, "--steps", "3", "--report-only")
    assert table_rows(results) == []


def test_a_table_of_another_name_trains_its_own_policies(tmp_path):
    benchmark = load_script(BENCHMARK, "integration_benchmark")
    family = benchmark.FAMILIES["franka"]
    default, other = (benchmark.parse_args(["--name", name]) for name in ("integration_strategies", "longer"))
    assert benchmark.policies_dir(family, 1, default, tmp_path) == tmp_path / "franka" / "seed1"
    assert benchmark.policies_dir(family, 1, other, tmp_path) == tmp_path / "franka" / "longer" / "seed1"


def test_a_setting_added_later_reads_older_records_as_made_with_its_default(tmp_path):
    benchmark = load_script(BENCHMARK, "integration_benchmark")
    view_only, proprio = (benchmark.parse_args(["--results-dir", str(tmp_path), *extra]) for extra in ([], ["--proprio"]))
    older = {key: value for key, value in benchmark.cell_settings(view_only).items() if key != "proprio"}
    path = benchmark.cell_path(view_only, "aloha", 0, "upper")
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"settings": older, "eval": {}, "samples_per_s": 1.0}))
    assert list(benchmark.recorded_cells(view_only)) == [("aloha", 0, "upper")]
    assert benchmark.recorded_cells(proprio) == {}
    command = benchmark.table_commands(proprio, {("aloha", 0, "upper"): {}})
    assert "--strategies upper --proprio" in command and "--proprio True" not in command
    every_default = {("aloha", 0, strategy): {} for strategy in benchmark.DEFAULT_STRATEGIES}
    assert "--strategies" not in benchmark.table_commands(view_only, every_default)
    with_jap_noshift = {**every_default, ("aloha", 0, "jap-noshift"): {}}
    assert "upper scratch-noshift jap-noshift upper-noshift" in benchmark.table_commands(view_only, with_jap_noshift)


def test_proprio_policies_are_trained_and_evaluated_on_the_state(tmp_path):
    import gymnasium as gym

    import latent_gym.envs  # noqa: F401  (registers the tasks)

    results = tmp_path / "results"
    run_benchmark(tmp_path / "work", results, "--proprio", "--strategies", "scratch")
    config = json.loads((tmp_path / "work" / "franka" / "tiny" / "seed0" / "scratch" / "config.json").read_text())
    state = gym.make("latent_gym/FrankaLiftCube-v0", obs_type="pixels_state", image_size=16).observation_space["state"]
    assert config["config"]["proprio_dim"] == state.shape[0] > 0
    record = json.loads((results / "tiny_cells" / "franka" / "seed0" / "scratch.json").read_text())
    assert {info["env_kwargs"]["obs_type"] for info in record["eval"].values()} == {"pixels_state"}
