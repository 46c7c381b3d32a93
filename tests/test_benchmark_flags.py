"""The benchmarks' tyro flags: each script's --help exits 0, and a bad value exits 2 with one error line."""

from pathlib import Path

import pytest

from fakes.scripts import run_script

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"

# script -> (flags with one bad value, the text the error line must quote)
BAD_VALUES = {
    "env_throughput.py": (["--steps", "5"], "got 5"),
    "expert_success.py": (["--noise", "-1"], "got (-1.0,)"),
    "frame_pair_dataset.py": (["--image-size", "30"], "got 30"),
    "integration_strategies.py": (["--families", "mars"], "got 'mars'"),
    "lam_quality.py": (["--minutes", "0"], "got 0.0"),
    "latent_action_space.py": (["--env", "nope/Nothing-v0"], "got 'nope/Nothing-v0'"),
    "perturbation_grid.py": (["--size", "10"], "got 10"),
    "rl_latent_vs_physical.py": (["--spaces", "joint"], "got 'joint'"),
    "suite_expert_success.py": (["--suite", "no-such-suite"], "got 'no-such-suite'"),
    "train_throughput.py": (["--warmup", "0"], "got 0"),
    "wrapper_overhead.py": (["--env-kwargs", "{bad"], "got '{bad'"),
}


@pytest.mark.parametrize("script", [*BAD_VALUES, "task_table.py"])
def test_help_exits_0(script):
    done = run_script(BENCHMARKS / script, "--help", timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith(f"usage: {script}")


@pytest.mark.parametrize("script", BAD_VALUES)
def test_a_bad_value_is_one_error_line_and_exit_2(script):
    flags, quoted = BAD_VALUES[script]
    done = run_script(BENCHMARKS / script, *flags, timeout=120, check=False)
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert done.returncode == 2 and len(errors) == 1, done.stderr[-2000:]
    assert errors[0].startswith(f"{script}: error: ") and quoted in errors[0]
    assert "Traceback" not in done.stderr


def test_task_table_refuses_a_value_for_its_boolean_flag():
    # Its only flag is a boolean: a value after it is a parse error (tyro's message, exit 2).
    done = run_script(BENCHMARKS / "task_table.py", "--write-readme", "maybe", timeout=120, check=False)
    assert done.returncode == 2 and "maybe" in done.stderr
