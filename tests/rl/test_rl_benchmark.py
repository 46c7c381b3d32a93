"""benchmarks/rl_latent_vs_physical.py: a plan of cached stages, its committed records and table.

Subprocess runs on a tiny budget (all three spaces), stopped by SIGTERM after the first stage and
resumed; the committed records rebuild the committed table to the byte.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from fakes.scripts import load_script, run_script

REPO = Path(__file__).resolve().parents[2]
BENCHMARK = REPO / "benchmarks" / "rl_latent_vs_physical.py"
TINY = ["--tasks", "FrankaLiftCube:1", "--steps", "64", "--eval-every", "32", "--eval-episodes", "2", "--ppo.n-steps", "8",
        "--ppo.batch-size", "16", "--ppo.max-episode-steps", "8", "--pipeline.episodes", "2", "--pipeline.steps", "2",
        "--pipeline.image-size", "16", "--pipeline.decoder-steps", "10", "--bc.episodes", "1", "--throughput-steps", "8",
        "--name", "tiny"]  # fmt: skip
SPACES = ["physical", "latent", "latent-bc"]


def run_benchmark(work: Path, results: Path, *extra: str, check: bool = True) -> subprocess.CompletedProcess:
    return run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--results-dir", str(results), *extra, check=check)


def table_spaces(results: Path) -> list[str]:
    rows = [line for line in (results / "tiny.md").read_text().splitlines() if line.startswith("| FrankaLiftCube |")]
    return [row.split("|")[2].strip() for row in rows]


def stop_after_first_stage(work: Path, results: Path) -> tuple[int, str, str]:
    """Run the benchmark and send it SIGTERM once its first stage is done; (status, stdout, stderr)."""
    command = [sys.executable, str(BENCHMARK), *TINY, "--work-dir", str(work), "--results-dir", str(results)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines = []
    for line in child.stdout:
        lines.append(line)
        if line.startswith("[done 1/"):
            child.send_signal(signal.SIGTERM)
            break
    out, err = child.communicate(timeout=300)
    return child.returncode, "".join(lines) + out, err


def test_a_stopped_run_resumes_reuses_its_stages_and_its_records_rebuild_the_table(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    status, out, err = stop_after_first_stage(work, results)
    assert status == 143, out[-2000:] + err[-2000:]
    assert "Traceback" not in err
    assert "stopped by SIGTERM" in err.strip().splitlines()[-1] and "rerun the same command to resume" in err

    again = run_benchmark(work, results)
    assert "stages already done" in again.stdout and "[start] collect" not in again.stdout  # the finished stage is reused
    for space in SPACES:
        record = json.loads((results / "tiny_runs" / "FrankaLiftCube" / space / "seed0.json").read_text())
        assert record["curve"]["steps"] == [0, 32, 64] and record["train_steps_per_s"] > 0
        assert (work / "stages" / "ppo" / record["stage"] / "output" / "model.zip").is_file()  # the agent stays in the work dir
        assert (record["decoder_report"] is None) == (space == "physical")
    cloning = record["settings"]["bc"]  # latent-bc's: the benchmark's cloning with --bc.episodes
    assert (cloning["episodes"], cloning["log_std"], cloning["critic_warmup"]) == (1, -3.0, 50_000)
    assert record["settings"]["latent_space"]["pipeline"]["episodes"] == 2
    assert table_spaces(results) == SPACES
    assert (results / "tiny_FrankaLiftCube.png").stat().st_size > 0
    assert set(json.loads((results / "tiny_runs" / "throughput.json").read_text())) == {f"FrankaLiftCube|{s}" for s in SPACES}

    # Recorded runs are not planned again; the records alone rebuild the table once the work dir is gone.
    third = run_benchmark(work, results)
    assert third.stdout.count("[skip]") == 3 and "0 runs to train, 0 stages" in third.stdout
    table = (results / "tiny.md").read_text()
    shutil.rmtree(work)
    (results / "tiny.md").unlink()
    only = run_benchmark(work, results, "--spaces", "physical", "--report-only")
    assert "[start]" not in only.stdout and not work.exists()
    assert (results / "tiny.md").read_text() == table  # one process of several still reports every setting on disk


def test_the_committed_records_rebuild_the_committed_table(tmp_path):
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    shutil.copytree(REPO / "benchmarks" / "results" / "rl_latent_vs_physical_runs", tmp_path / "rl_latent_vs_physical_runs")
    path = benchmark.report(benchmark.Args(results_dir=str(tmp_path), report_only=True), ["--report-only"])
    assert path.read_text() == (REPO / "benchmarks" / "results" / "rl_latent_vs_physical.md").read_text()


def test_nested_ppo_flags_and_seed_selection_reach_the_records(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    extra = [
        "--spaces",
        "physical",
        "--tasks",
        "FrankaLiftCube:3",
        "--seeds",
        "1",
        "--ppo.target-kl",
        "0.05",
        "--ppo.gamma",
        "0.95",
    ]
    run_benchmark(work, results, *extra)
    records = results / "tiny_runs" / "FrankaLiftCube" / "physical"
    assert sorted(p.name for p in records.glob("*.json")) == ["seed1.json"]
    settings = json.loads((records / "seed1.json").read_text())["settings"]
    assert (settings["ppo"]["target_kl"], settings["ppo"]["gamma"]) == (0.05, 0.95) and "bc" not in settings
    assert not (work / "stages" / "lam").exists()  # the physical space needs no latent space
    for flag, field in (("--ppo.gama", "--ppo.gamma"), ("--bc.episode", "--bc.episodes")):
        bad = run_benchmark(work, results, flag, "3", check=False)
        assert bad.returncode == 2 and flag in bad.stderr and field in bad.stderr


def test_records_written_before_a_setting_existed_match_as_they_were_trained(tmp_path):
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    args = benchmark.Args(results_dir=str(tmp_path))
    current = benchmark.run_settings(args, "latent-bc")
    legacy = {key: value for key, value in current.items() if key not in ("bc", "latent_space")}
    record = {"settings": {**legacy, "bc_episodes": 50}}
    assert benchmark.matches(record, benchmark.run_settings(args, "physical"), "physical")  # it clones nothing
    assert benchmark.matches(record, benchmark.run_settings(args, "latent"), "latent")  # the latent space of then
    assert not benchmark.matches(record, current, "latent-bc")  # it cloned 50 episodes as BCConfig's defaults
    as_then = benchmark.Args(bc=benchmark.BCConfig(episodes=50, log_std=-1.0, critic_warmup=0, fixed_obs_statistics=False))
    assert benchmark.matches(record, benchmark.run_settings(as_then, "latent-bc"), "latent-bc")
    smaller = benchmark.Args(pipeline=benchmark.dataclasses.replace(benchmark.BENCHMARK_PIPELINE, steps=20))
    assert not benchmark.matches(record, benchmark.run_settings(smaller, "latent"), "latent")  # another latent space


def test_the_table_command_keeps_the_settings_and_drops_how_processes_split_the_runs():
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    argv = ["--spaces", "latent", "physical", "--steps", "500", "--tasks", "FrankaLiftCube:3", "--seeds", "1", "2",
            "--bc.episodes", "600", "--bc.log-std", "-3", "--threads", "1", "--workers", "2", "--name", "x"]  # fmt: skip
    assert benchmark.settings_flags(argv) == ["--steps", "500", "--bc.episodes", "600", "--bc.log-std", "-3", "--name", "x"]


PCA = "latent-pca=latent:latent_box=pca,log_std_init=-2,hold_steps=2"


def test_a_variant_adds_its_own_runs_and_leaves_the_spaces_stages_and_settings_alone(tmp_path):
    benchmark = load_script(BENCHMARK, "rl_benchmark")
    plain = benchmark.Args(tasks=("FrankaLiftCube:1",), spaces=("physical", "latent"), results_dir=str(tmp_path))
    with_variant = benchmark.dataclasses.replace(plain, variants=(PCA,), spaces=("physical", "latent", "latent-pca"))
    before = benchmark.build_plan(plain, log=lambda _: None).graph.stages
    after = benchmark.build_plan(with_variant, log=lambda _: None)
    assert set(before) < set(after.graph.stages)  # every stage of the spaces keeps its key
    stage = after.graph.stages[after.runs[("FrankaLiftCube", "latent-pca", 0)]]
    assert stage.config["space"] == "latent" and "demos" in stage.inputs  # the PCA box is fitted to the labelled states
    assert {key: stage.config["ppo"][key] for key in ("latent_box", "log_std_init", "hold_steps")} == {
        "latent_box": "pca", "log_std_init": -2.0, "hold_steps": 2}  # fmt: skip
    settings = benchmark.run_settings(with_variant, "latent-pca")
    assert settings["space"] == "latent" and settings["ppo"]["log_std_init"] == -2.0
    assert benchmark.run_settings(with_variant, "latent") == benchmark.run_settings(plain, "latent")
    assert not benchmark.matches({"settings": benchmark.run_settings(plain, "latent")}, settings, "latent")
    for bad, message in (("latent=latent:hold_steps=2", "new NAME"), ("x=joint:hold_steps=2", "SPACE one of"),
                         ("x=latent:hold=2", "not a PPOConfig field"), ("x=latent:hold_steps=two", "where a int belongs"),
                         ("x=latent:latent_box=ica", "latent_box must be one of")):  # fmt: skip
        with benchmark_raises(message):
            benchmark.Args(variants=(bad,))


def benchmark_raises(message: str):
    import pytest

    return pytest.raises(ValueError, match=message)


def test_a_variant_trains_through_the_pca_box_and_reports_its_own_row(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    run_benchmark(work, results, "--variants", PCA, "--spaces", "physical", "latent-pca")
    record = json.loads((results / "tiny_runs" / "FrankaLiftCube" / "latent-pca" / "seed0.json").read_text())
    assert record["space"] == "latent-pca" and record["settings"]["space"] == "latent"
    # env steps: one rollout of 8 decisions x 8 sub-envs, 2 env steps each, passes the budget (64) and ends the run
    assert record["curve"]["steps"] == [0, 32, 64]
    output = work / "stages" / "ppo" / record["stage"] / "output"
    assert (output / "latent_basis" / "model.safetensors").is_file()
    assert table_spaces(results) == ["physical", "latent-pca"]
    assert "Variants (`--variants`" in (results / "tiny.md").read_text()
