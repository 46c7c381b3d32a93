"""The one flag mechanism: help from field docstrings, and every kind of bad input exits 2."""

import pytest

from latent_gym.cli import SUBCOMMANDS, main


def test_top_level_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    printed = capsys.readouterr().out
    assert all(name in printed for name in SUBCOMMANDS)
    assert main([]) == 2 and "COMMAND" in capsys.readouterr().err
    assert main(["no-such-command"]) == 2 and "no-such-command" in capsys.readouterr().err


@pytest.mark.parametrize(
    "command, flag, docstring",
    [
        ("collect", "--env", "Gymnasium id"),
        ("merge", "--out", "New recording folder"),
        ("train-lam", "--lam.width", "Base channel count"),
        ("train-lam", "--steps", "Number of optimizer steps"),
        ("fit-decoder", "--hidden-sizes", "Widths of the MLP's hidden layers"),
        ("score", "--val-fraction", "Fraction of episodes held out"),
        ("demo", "--latent-dim", "d_z of the LAM"),
    ],
)
def test_command_help_shows_each_flag_with_its_field_docstring(capsys, command, flag, docstring):
    assert main([command, "--help"]) == 0
    printed = " ".join(capsys.readouterr().out.split())  # help wraps lines inside boxes
    assert flag in printed and docstring in printed


@pytest.mark.parametrize(
    "argv, problem",
    [
        (["collect", "--env", "x", "--out", "o", "--episodes", "0"], "episodes"),
        (["collect", "--env", "x", "--out", "o", "--episodes", "1", "--policy", "clever"], "clever"),
        (["score", "--lam", "a", "--data", "d", "--max-pairs", "1"], "max_pairs"),
        (["fit-decoder", "--lam", "a", "--data", "d", "--out", "o", "--kind", "tree"], "tree"),
        (["fit-decoder", "--lam", "a", "--data", "d", "--out", "o", "--steps", "0"], "steps"),
        (["merge", "--out", "o"], "shard"),
    ],
)
def test_a_value_a_config_rejects_exits_2_with_one_line(tmp_path, monkeypatch, capsys, argv, problem):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith(f"latent-gym {argv[0]}: error: ") and problem in error[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv",
    [["collect", "--episodes", "many", "--env", "x", "--out", "o"], ["score", "--no-such-flag"], ["demo", "--lam-set", "x=1"]],
)
def test_a_parse_error_exits_2(capsys, argv):
    assert main(argv) == 2
    assert argv[1] in capsys.readouterr().err
