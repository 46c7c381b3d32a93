"""Running studies: the tiny preset end to end, reruns that recompute nothing, resuming after a kill,
shards that add up to the whole, failed stages that keep their log and stop nothing else."""

import csv
import json

import pytest

from fakes.study import StageCalls, compared_rows, micro_spec, quiet
from latent_gym.study import cell_states, format_status, load_spec, run_study


def test_the_tiny_preset_runs_end_to_end(tmp_path, monkeypatch):
    out = tmp_path / "tiny"
    result = run_study("tiny", out, threads=1, log=quiet)
    assert result.ok and result.cells == 4
    assert [cell.state for cell in cell_states(out)] == ["done"] * 4
    with open(out / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4 and {row["strategy"] for row in rows} == {"dap", "lap"}
    for row in rows:
        for column in ("linear_probe", "mlp_probe", "ssim_gain", "mse_gain", "composite", "success", "training_s"):
            assert row[column] != "", (row["cell"], column)
        assert row["fdm_head"] == "gated" and row["n_episodes"] == "2"
        assert float(row["effective_reg_strength"]) == pytest.approx(float(row["reg_weight"]) * 3 * 16 * 16)
    report = (out / "report.md").read_text()
    for heading in ("## Cells", "## Q1", "## Q2", "## Q3", "## Q4", "## Q5", "## FDM output head", "## Cost"):
        assert heading in report
    assert "the paper picks 1e-07" in report and "Frozen components: none" in report
    assert (out / "figures" / "success_vs_lambda.png").is_file()

    # A second run recomputes nothing: every stage is found done under its key.
    calls = StageCalls(monkeypatch)
    again = run_study(load_spec("tiny"), out, threads=1, log=quiet, report=False)
    assert again.ok and calls.total == 0


def test_resume_after_a_kill_loses_nothing_finished(tmp_path, monkeypatch, micro_whole):
    out = tmp_path / "killed"
    # Killed inside the second policy stage, after its work, before it was marked done.
    calls = StageCalls(monkeypatch, stop=("policy", 2))
    with pytest.raises(KeyboardInterrupt):
        run_study(micro_spec(), out, threads=1, log=quiet, report=False)
    first = dict(calls.counts)
    states = {cell.id: cell.state for cell in cell_states(out)}
    assert "interrupted" in states.values() and "done" in states.values()
    assert "interrupted" in format_status(out)

    monkeypatch.undo()
    calls = StageCalls(monkeypatch)
    assert run_study(micro_spec(), out, threads=1, log=quiet, report=False).ok
    # Only the interrupted stage and those after it ran again.
    assert not {"collect", "dataset", "lam", "score", "annotate"} & set(calls.counts)
    assert calls.counts["policy"] == 3 - first["policy"] + 1
    assert compared_rows(out) == compared_rows(micro_whole)


def test_shard_halves_add_up_to_the_whole(tmp_path, micro_whole, monkeypatch):
    out = tmp_path / "sharded"
    ran = []
    for shard in ("0/2", "1/2"):
        calls = StageCalls(monkeypatch)
        result = run_study(micro_spec(), out, shard=shard, threads=1, log=quiet, report=False)
        assert result.ok
        ran.append(dict(calls.counts))
        monkeypatch.undo()
    assert ran[0].get("collect", 0) == 3 and "collect" not in ran[1]  # shard 1 reuses shard 0's data
    assert compared_rows(out) == compared_rows(micro_whole)


def test_changing_an_axis_reruns_only_its_dependants(tmp_path, monkeypatch, micro_whole):
    import shutil

    out = tmp_path / "more"
    shutil.copytree(micro_whole, out, symlinks=True)
    calls = StageCalls(monkeypatch)
    spec = micro_spec(**{"regularizer = { vae = [1e-7] }": "regularizer = { vae = [1e-7, 1e-2] }"})
    assert run_study(spec, out, threads=1, log=quiet, report=False).ok
    assert calls.counts == {"lam": 1, "score": 1, "annotate": 1, "pretrain": 1, "policy": 2, "eval": 2}


def test_a_failed_stage_keeps_its_log_and_stops_nothing_else(tmp_path, monkeypatch):
    from latent_gym.study import stages

    def broken(context):
        print("about to fail")
        raise RuntimeError("the LAM diverged")

    monkeypatch.setitem(stages.STAGE_FUNCTIONS, "lam", broken)
    out = tmp_path / "failing"
    result = run_study(micro_spec(), out, threads=1, log=quiet, report=False)
    assert not result.ok
    states = {cell.id: cell for cell in cell_states(out)}
    assert states["scratch.s0"].state == "done"  # needs no LAM: it ran
    failed = states["lapo.vae(1e-07).d4.gated.raw.dap.s0"]
    assert failed.state == "failed" and "the LAM diverged" in failed.error
    log = failed.log.read_text()
    assert "about to fail" in log and "Traceback" in log and "RuntimeError: the LAM diverged" in log
    record = json.loads((failed.log.parent / "stage.json").read_text())
    assert record["state"] == "failed" and record["attempts"] == 1
    # The rerun retries the failed stage (now fixed) and finishes the study.
    monkeypatch.undo()
    assert run_study(micro_spec(), out, threads=1, log=quiet, report=False).ok
    assert {cell.state for cell in cell_states(out)} == {"done"}


def test_a_process_pool_gives_the_results_of_one_process(tmp_path, micro_whole):
    out = tmp_path / "pool"
    spec = micro_spec(**{'strategy = ["scratch", "dap", "lap"]': 'strategy = ["scratch", "dap"]'})
    assert run_study(spec, out, workers=2, threads=1, log=quiet, report=False).ok
    whole = compared_rows(micro_whole)
    assert compared_rows(out) == {cell: whole[cell] for cell in ("scratch.s0", "lapo.vae(1e-07).d4.gated.raw.dap.s0")}


def test_a_stage_another_process_holds_is_waited_for(tmp_path, monkeypatch):
    import os
    import socket
    import threading

    from latent_gym.study import backends, build_plan
    from latent_gym.study.cache import LOCK_FILE, stage_dir

    monkeypatch.setattr(backends, "BUSY_RETRY_S", 0.2)
    spec = micro_spec(**{'strategy = ["scratch", "dap", "lap"]': 'strategy = ["scratch"]'})
    first = build_plan(spec).needed()[0]
    lock = stage_dir(tmp_path / "held", first) / LOCK_FILE
    lock.parent.mkdir(parents=True)
    lock.write_text(json.dumps({"host": socket.gethostname(), "pid": os.getpid()}))  # a live owner
    out = tmp_path / "held"
    states = []
    timer = threading.Timer(1.0, lambda: (states.append(cell_states(out)[0].state), lock.unlink()))
    timer.start()
    calls = StageCalls(monkeypatch)
    assert run_study(spec, out, threads=1, log=quiet, report=False).ok
    timer.join()
    assert states == ["running"]  # shown as running while the other process held it
    assert calls.counts["collect"] == 3  # then run here, once


def test_a_stop_is_passed_on_to_the_pool_workers():
    import time
    from concurrent.futures.process import BrokenProcessPool

    from latent_gym.study.backends import PoolBackend

    backend = PoolBackend(workers=1)
    future = backend.pool.submit(time.sleep, 60)  # a worker busy with something that ignores no signal
    while not any(p.is_alive() for p in backend.pool._processes.values()):
        time.sleep(0.05)
    started = time.monotonic()
    backend.stop()
    with pytest.raises(BrokenProcessPool):  # SIGTERM ended the worker rather than waiting a minute
        future.result(timeout=30)
    assert time.monotonic() - started < 30
    backend.close()
