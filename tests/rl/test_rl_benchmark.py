"""Subprocess smoke run of benchmarks/rl_latent_vs_physical.py: all three spaces, a tiny budget, then a resume."""

import json
import subprocess
from pathlib import Path

from fakes.scripts import load_script, run_script

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "rl_latent_vs_physical.py"
TINY = ["--tasks", "FrankaLiftCube:1", "--steps", "64", "--eval-every", "32", "--eval-episodes", "2", "--n-steps", "8",
        "--batch-size", "16", "--max-episode-steps", "8", "--pipeline-episodes", "2", "--pipeline-steps", "2",
        "--pipeline-image-size", "16", "--pipeline-decoder-steps", "10", "--bc", "episodes=1", "--throughput-steps", "8",
        "--name", "tiny"]  # fmt: skip


def run_benchmark(work: Path, results: Path, *extra: str) -> subprocess.CompletedProcess:
    return run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--results-dir", str(results), *extra)


def test_benchmark_writes_curves_and_table_and_skips_finished_runs(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    first = run_benchmark(work, results)
    for space in ("physical", "latent", "latent-bc"):
        record = json.loads((results / "tiny_runs" / "FrankaLiftCube" / space / "seed0.json").read_text())
        assert (work / "FrankaLiftCube" / space / "seed0").is_dir()  # the agent's checkpoints stay in the work dir
        assert record["curve"]["steps"] == [0, 32, 64] and record["train_steps_per_s"] > 0
        assert f"[train] FrankaLiftCube {space} seed 0" in first.stdout
    cloning = record["settings"]["bc"]  # latent-bc's: the benchmark's cloning with --bc's episodes
    assert (cloning["episodes"], cloning["log_std"], cloning["critic_warmup"]) == (1, -3.0, 50_000)
    table = (results / "tiny.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| FrankaLiftCube |")]
    assert [row.split("|")[2].strip() for row in rows] == ["physical", "latent", "latent-bc"]
    assert (results / "tiny_FrankaLiftCube.png").stat().st_size > 0
    assert set(json.loads((results / "tiny_runs" / "throughput.json").read_text())) == {
        f"FrankaLiftCube|{s}" for s in ("physical", "latent", "latent-bc")
    }
    again = run_benchmark(work, results)
    assert "[train]" not in again.stdout and again.stdout.count("[skip]") == 3
    # One process of several (disjoint --spaces) still reports every setting on disk, and the records
    # alone rebuild the table where the work dir (checkpoints, pipelines) is gone.
    (results / "tiny.md").unlink()
    only = run_benchmark(tmp_path / "gone", results, "--spaces", "physical", "--report-only")
    assert "[train]" not in only.stdout and "[throughput]" not in only.stdout
    rows = [line for line in (results / "tiny.md").read_text().splitlines() if line.startswith("| FrankaLiftCube |")]
    assert [row.split("|")[2].strip() for row in rows] == ["physical", "latent", "latent-bc"]


def test_ppo_overrides_and_seed_selection_reach_the_saved_runs(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    extra = ["--spaces", "physical", "--tasks", "FrankaLiftCube:3", "--seeds", "1", "--ppo", "target_kl=0.05", "gamma=0.95"]
    run_benchmark(work, results, *extra)
    records = results / "tiny_runs" / "FrankaLiftCube" / "physical"
    assert sorted(p.name for p in records.glob("*.json")) == ["seed1.json"]
    settings = json.loads((records / "seed1.json").read_text())["settings"]
    assert (settings["ppo"]["target_kl"], settings["ppo"]["gamma"]) == (0.05, 0.95) and "bc" not in settings
    bad = run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--ppo", "gama=0.9", timeout=120, check=False)
    assert bad.returncode != 0 and "gama" in bad.stderr and "gamma" in bad.stderr
    bad = run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--bc", "episode=3", timeout=120, check=False)
    assert bad.returncode != 0 and "episode=3" in bad.stderr and "episodes" in bad.stderr


def test_records_written_before_the_bc_flag_match_as_they_were_trained(tmp_path):
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    args = benchmark.parse_args([*TINY, "--results-dir", str(tmp_path)])
    legacy = {key: value for key, value in benchmark.run_settings(args, "latent-bc").items() if key != "bc"}
    path = tmp_path / "seed0.json"
    path.write_text(json.dumps({"settings": {**legacy, "bc_episodes": 50}}))
    assert benchmark.finished(path, args, "physical") and benchmark.finished(path, args, "latent")  # they clone nothing
    assert not benchmark.finished(path, args, "latent-bc", say=False)  # it cloned 50 episodes as BCConfig's defaults
    as_then = benchmark.parse_args([*TINY, "--bc", "episodes=50", "log_std=-1", "critic_warmup=0", "fixed_obs_statistics=false"])
    assert benchmark.finished(path, as_then, "latent-bc")


def test_the_table_command_keeps_the_settings_and_drops_how_processes_split_the_runs():
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    argv = ["--spaces", "latent", "physical", "--steps", "500", "--tasks", "FrankaLiftCube:3", "--seeds", "1", "2",
            "--bc", "episodes=600", "log_std=-3", "--threads", "1", "--name", "x"]  # fmt: skip
    assert benchmark.settings_flags(argv) == ["--steps", "500", "--bc", "episodes=600", "log_std=-3", "--name", "x"]
