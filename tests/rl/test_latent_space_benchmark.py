"""benchmarks/latent_space_analysis.py: the RL benchmark's latent space, measured, on a tiny pipeline."""

from pathlib import Path

from fakes.scripts import load_script, run_script

REPO = Path(__file__).resolve().parents[2]
BENCHMARK = REPO / "benchmarks" / "latent_space_analysis.py"
TINY = ["--pipeline.episodes", "2", "--pipeline.steps", "2", "--pipeline.image-size", "16", "--pipeline.decoder-steps", "10",
        "--box-samples", "200", "--steps-per-latent", "2", "--log-stds", "-1", "-3", "--name", "tiny"]  # fmt: skip


def test_it_builds_the_rl_benchmarks_lam_and_decoder(tmp_path):
    from latent_gym.pipeline import add_pipeline
    from latent_gym.study.plan import StageGraph

    analysis = load_script(BENCHMARK, "latent_space_analysis_script")
    rl = load_script(REPO / "benchmarks" / "rl_latent_vs_physical.py", "rl_latent_vs_physical_script")
    benchmark = rl.build_plan(
        rl.Args(tasks=("FrankaLiftCube:1",), spaces=("latent",), results_dir=str(tmp_path)), log=lambda _: None
    )
    ours = add_pipeline(StageGraph(), analysis.pipeline_config(analysis.Args()))
    assert ours.decoder == benchmark.decoders["FrankaLiftCube"]  # the same stage key: the same LAM, data and decoder
    assert analysis.CLONE_LOG_STD == rl.BENCHMARK_BC.log_std
    assert analysis.Args().log_stds[0] == rl.PPOConfig().log_std_init


def test_a_tiny_run_writes_the_tables_and_the_plot_and_reuses_its_pipeline(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    first = run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--results-dir", str(results))
    assert "[start] lam" in first.stderr
    text = (results / "tiny.md").read_text()
    assert text.startswith("# The latent action space of the RL benchmark, measured (FrankaLiftCube)")
    assert "Measured " in text and "latent_space_analysis.py --pipeline.episodes 2" in text
    for heading in (
        "## 1. The annotated expert latents",
        "## 2. One Gaussian exploration step",
        "## 3. What the decoder reaches",
    ):
        assert heading in text
    step_rows = [line for line in text.splitlines() if line.startswith(("| latent | ", "| physical | "))]
    assert [row.split("|")[2].strip() for row in step_rows] == ["0.37", "0.37", "0.05", "0.05"]  # every origin, then those
    assert [row.split("|")[1].strip() for row in text.splitlines() if "expert gripper closed" in row] == [
        "latent, expert gripper closed", "physical, expert gripper closed"] * 2  # fmt: skip
    assert "| physical box, uniform | 1.00 1.00 1.00 1.00 1.00 1.00 1.00 |" in text  # 200 uniform points fill 20 bins
    assert "## 4. The PCA box" in text
    names = [line.split("|")[1].strip() for line in text.splitlines() if line.startswith("| PCA box ")]
    assert [name for name in names if "(" not in name] == ["PCA box 90%", "PCA box 95%", "PCA box 99%"]  # one basis each
    assert sum(name.endswith(", uniform") for name in names) == 3  # and its reach
    step_lines = [line for line in text.splitlines() if line.count("|") == 11]
    steps = [line.split("|")[1:3] for line in step_lines if line.startswith(("| unit box", "| PCA"))]
    assert [box.split("(")[0].strip() for box, _ in steps] == ["unit box", "PCA box 90%", "PCA box 95%", "PCA box 99%"] * 2
    assert [sigma.strip() for _, sigma in steps] == ["0.37"] * 4 + ["0.05"] * 4
    assert (results / "tiny.png").stat().st_size > 10_000

    again = run_script(BENCHMARK, *TINY, "--work-dir", str(work), "--results-dir", str(results))
    assert "stages already done" in again.stderr and "[start]" not in again.stderr
