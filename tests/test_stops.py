"""latent_gym.stops: a stop signal becomes Stopped, one line on stderr and 128 + its number."""

import os
import pickle
import signal

import pytest

from latent_gym.stops import Stopped, StopRequests, raise_on_signals, run_until_stopped


def test_stopped_names_the_signal_and_survives_pickling():
    stop = Stopped("SIGTERM", "dap: pretraining at step 3 of 6")
    assert stop.exit_status == 143 and Stopped("SIGINT").exit_status == 130
    assert (
        str(stop)
        == "dap: pretraining at step 3 of 6 stopped by SIGTERM (its checkpoint is kept; rerun the same command to resume)"
    )
    again = pickle.loads(pickle.dumps(stop))  # a pool worker's stop reaches the parent whole
    assert isinstance(again, KeyboardInterrupt) and str(again) == str(stop) and again.exit_status == 143


def test_a_signal_outside_a_loop_ends_the_run_with_one_line(capsys):
    def run():
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("the signal did not stop the run")

    before = signal.getsignal(signal.SIGTERM)
    assert run_until_stopped("prog", run) == 143
    err = capsys.readouterr().err
    assert err == "prog: stopped by SIGTERM (finished work is kept; rerun the same command to resume)\n"
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_loop_checkpoints_before_it_stops_and_restores_the_outer_handler():
    saved = []
    with raise_on_signals():
        outer = signal.getsignal(signal.SIGTERM)
        with pytest.raises(Stopped, match="loop at step 2 stopped by SIGTERM"):
            with StopRequests() as stops:
                for step in range(1, 5):
                    if step == 2:
                        os.kill(os.getpid(), signal.SIGTERM)  # only a flag inside the loop
                    if stops.signal_name:
                        saved.append(step)
                        raise stops.stop(f"loop at step {step}")
        assert signal.getsignal(signal.SIGTERM) is outer
    assert saved == [2]


def test_command_statuses_pass_through_and_script_results_exit_zero():
    assert run_until_stopped("prog", lambda: 2) == 2
    assert run_until_stopped("prog", lambda: 0.75) == 0  # a script's success rate is not a status
    assert run_until_stopped("prog", lambda: True) == 0
