"""`latent-gym study run/status/report`: exit codes and one-line errors."""

import pytest

from fakes.study import MICRO
from latent_gym.cli import main


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["study"], "usage: latent-gym study"),
        (["study", "bogus"], "latent-gym study: error: unknown study command 'bogus'; commands: run, status, report"),
        (
            ["study", "run", "no-such-spec", "--out", "x"],
            "latent-gym study: error: spec 'no-such-spec' is neither a TOML file nor a preset",
        ),
        (["study", "run", "tiny", "--out", "x", "--shard", "2/2"], "latent-gym study: error: --shard must be I/N"),
        (
            ["study", "run", "tiny", "--out", "x", "--backend", "slurm"],
            "latent-gym study: error: --backend must be one of ['local', 'ray'], got 'slurm'",
        ),
        (
            ["study", "run", "tiny", "--out", "x", "--address", "ray://h:1"],
            "latent-gym study: error: --address 'ray://h:1' is for --backend ray",
        ),
        (["study", "status", "no-such-dir"], "latent-gym study: error: no-such-dir is not a study folder (no plan.json)"),
        (["study", "report", "no-such-dir"], "latent-gym study: error: no-such-dir is not a study folder"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_bad_spec_value_is_quoted(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(MICRO.replace("latent_dim = [4]", 'latent_dim = ["four"]'))
    assert main(["study", "run", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "latent-gym study: error: [axes] latent_dim: values must be integers >= 1, got 'four'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_run_exits_1_when_a_stage_fails_and_status_and_report_exit_0(tmp_path, capsys, monkeypatch):
    from latent_gym.study import stages

    def broken(context):
        raise RuntimeError("no")

    monkeypatch.setitem(stages.STAGE_FUNCTIONS, "annotate", broken)
    spec = tmp_path / "micro.toml"
    spec.write_text(MICRO.replace('strategy = ["scratch", "dap", "lap"]', 'strategy = ["dap"]'))
    out = tmp_path / "out"
    assert main(["study", "run", str(spec), "--out", str(out), "--threads", "1"]) == 1
    captured = capsys.readouterr()
    assert "| failed |" in captured.out and "stage(s) failed or were blocked" in captured.err
    assert main(["study", "status", str(out)]) == 0
    assert "1 failed" in capsys.readouterr().out
    assert main(["study", "report", str(out)]) == 0
    assert (out / "report.md").is_file() and (out / "results.csv").is_file()


def test_the_ray_backend_without_ray_names_the_extra(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    assert main(["study", "run", "tiny", "--out", str(tmp_path / "out"), "--backend", "ray"]) == 2
    assert "pip install 'latent-gym[distributed]'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("module", "stage", "message"),
    [
        ("latent_gym.training.trainer", "lam", "LAM training at step 2 of 3 stopped by SIGTERM"),
        ("latent_gym.policies.training", "pretrain", "dap: pretraining at step 2 of 3 stopped by SIGTERM"),
    ],
)
def test_a_stop_ends_the_run_with_one_line_and_the_rerun_resumes(
    tmp_path, capsys, monkeypatch, micro_whole, module, stage, message
):
    import importlib

    from fakes.signals import signal_at_call
    from fakes.study import compared_rows
    from latent_gym.study import cell_states

    spec = tmp_path / "micro.toml"
    spec.write_text(MICRO.replace('strategy = ["scratch", "dap", "lap"]', 'strategy = ["dap"]'))
    out = tmp_path / "out"
    signal_at_call(monkeypatch, importlib.import_module(module), "optimizer_step", 2)
    assert main(["study", "run", str(spec), "--out", str(out), "--threads", "1"]) == 143
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        err.strip().splitlines()[-1] == f"latent-gym study: {message} (its checkpoint is kept; rerun the same command to resume)"
    )
    assert "interrupted" in {cell.state for cell in cell_states(out)}
    monkeypatch.undo()
    assert main(["study", "run", str(spec), "--out", str(out), "--threads", "1"]) == 0
    cell = "lapo.vae(1e-07).d4.gated.raw.dap.s0"
    assert compared_rows(out)[cell] == compared_rows(micro_whole)[cell]  # resumed, not different
