"""Study progress: `[done k/n, ~ETA]` log lines of a run, and `study status` on a half-finished
study prints the stages left and the estimated time left (per stage kind, from the finished ones)."""

import re

import pytest

from fakes.study import StageCalls, micro_spec
from latent_gym.cli import main
from latent_gym.study import run_study
from latent_gym.study.status import TimeLeft, format_duration, progress_bar


def test_a_half_finished_study_prints_the_stages_left_and_an_eta(tmp_path, monkeypatch, capsys):
    out = tmp_path / "half"
    lines = []
    StageCalls(monkeypatch, stop=("policy", 2))  # killed inside the second policy stage
    with pytest.raises(KeyboardInterrupt):
        run_study(micro_spec(), out, threads=1, log=lines.append, report=False)
    done_lines = [line for line in lines if line.startswith("[done ")]
    assert done_lines and all(re.match(r"\[done \d+/\d+, (~\d+ (s|min|h) left|no estimate yet|~)", line) for line in done_lines)
    # Once a stage of every kind left has finished, the line is a plain estimate.
    assert any(re.match(r"\[done \d+/\d+, ~\d+ s left\]", line) for line in done_lines), done_lines
    assert "untimed" in done_lines[0] and "+4 more]" in done_lines[0]  # only the collect stages are timed yet

    assert main(["study", "status", str(out)]) == 0
    printed = capsys.readouterr().out
    stages = re.search(r"stages \[[#-]{20}\] (\d+)/(\d+) done, (\d+) left \(([^)]*)\); (.*)", printed)
    assert stages, printed
    done, total, left = (int(stages.group(i)) for i in (1, 2, 3))
    assert 0 < done < total and done + left == total
    assert stages.group(4) == "2 policy, 2 eval"  # the interrupted DAP cell's and the LAP cell's
    # The scratch cell's policy and eval stages finished before the stop: both kinds are timed.
    assert re.fullmatch(r"~\d+ s left at the mean duration of each kind's finished stages", stages.group(5)), stages.group(5)

    monkeypatch.undo()
    lines.clear()
    assert run_study(micro_spec(), out, threads=1, log=lines.append, report=False).ok
    assert re.search(r", ~\d+ s left, in ", lines[0])  # the start line estimates from what the first run timed
    assert lines[-1].startswith(f"[done {total}/{total}, nothing left]")
    assert f"stages [{'#' * 20}] {total}/{total} done\n" in _status(out, capsys)


def _status(out, capsys) -> str:
    assert main(["study", "status", str(out)]) == 0
    return capsys.readouterr().out


def test_time_left_is_the_mean_of_each_kinds_finished_stages_times_those_left():
    time_left = TimeLeft(2, 6, {"lam": [10.0, 20.0]}, {"lam": 1, "policy": 3}, parallel=1)
    assert time_left.seconds == 15.0 and time_left.untimed == ["policy"]
    assert time_left.eta() == "~15 s left + untimed policy"
    time_left.finished("policy", {"state": "done", "seconds": 30.0})
    assert time_left.eta() == "~75 s left" and time_left.done == 3  # 15 + 2 * 30 s
    time_left.finished("policy", {"state": "failed", "seconds": 1.0})  # not run again, not timed
    assert time_left.seconds == 45.0 and time_left.left == 2
    assert TimeLeft(0, 4, {"lam": [100.0]}, {"lam": 4}, parallel=4).seconds == 100.0
    assert [format_duration(s) for s in (45, 600, 3 * 3600)] == ["45 s", "10 min", "3.0 h"]
    assert progress_bar(1, 4, width=8) == "[##------]"
