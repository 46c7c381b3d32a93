"""The shared training loop on a linear model: schedule, logged windows, checkpoints, stops, resume streams."""

import json
import math
import os
import signal

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from latent_gym.stops import Stopped, StopRequests
from latent_gym.training import trainer_state as ckpt
from latent_gym.training.distributed import DistContext
from latent_gym.training.loop import Metrics, Schedule, TrainingLoop, checkpoint_run, resume_run, seed_rank


def regression(groups: int = 1):
    """A linear model, its squared-error loss and an endless stream of random batches."""
    torch.manual_seed(0)
    model = torch.nn.Linear(3, 1)
    if groups == 1:
        optimizer = torch.optim.SGD(model.parameters(), lr=0.1)
    else:
        optimizer = torch.optim.SGD([{"params": [model.weight], "name": "weight"}, {"params": [model.bias], "name": "bias"}])

    def loss(batch):
        error = model(batch) - batch.sum(1, keepdim=True)
        return (error**2).mean(), {"abs_error": error.abs().mean().detach()}

    def batches():
        while True:
            yield torch.randn(4, 3)

    return model, optimizer, loss, batches


def test_schedule_warms_up_then_decays_to_its_floor_per_group():
    schedule = Schedule((1.0, 0.5), steps=110, warmup_steps=10, min_lr_ratio=0.1)
    assert schedule(0) == pytest.approx([0.1, 0.05])
    assert schedule(10) == pytest.approx([1.0, 0.5])
    assert schedule(60) == pytest.approx([0.55, 0.275])
    assert schedule(110) == pytest.approx([0.1, 0.05]) == schedule(500)
    constant = Schedule((1.0,), steps=110, warmup_steps=10, cosine=False)
    assert constant(4) == pytest.approx([0.5]) and constant(60) == [1.0]
    assert Schedule.constant(3e-3)(7) == [3e-3]


def test_windows_hold_the_mean_statistics_and_learning_rates(tmp_path):
    model, optimizer, loss, batches = regression(groups=2)
    metrics = Metrics(tmp_path / "metrics.jsonl")
    losses = []

    def recording(batch):
        value, stats = loss(batch)
        losses.append(float(value.detach()))
        return value, stats

    schedule = Schedule((0.1, 0.2), steps=5)
    loop = TrainingLoop(recording, optimizer, schedule, steps=5, metrics=metrics, log_every=2, samples_per_step=4,
                        record=lambda step: {"epoch": step // 3})  # fmt: skip
    assert loop.run(batches()) == "completed" and loop.step == 5
    assert [r["step"] for r in loop.history] == [2, 4, 5]  # every log_every steps and the last
    assert [r["loss"] for r in loop.history] == pytest.approx([np.mean(losses[:2]), np.mean(losses[2:4]), losses[4]])
    last = loop.history[-1]
    assert (
        last["epoch"] == 1
        and last["lr_weight"] == pytest.approx(schedule(4)[0])
        and last["lr_bias"] == pytest.approx(schedule(4)[1])
    )
    assert {"abs_error", "elapsed_s", "samples_per_s"} <= set(last)
    assert [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()] == loop.history


def test_periodic_saves_skip_the_last_step_and_no_batch_is_drawn_past_it():
    model, optimizer, loss, _ = regression()
    drawn, saved = [], []

    def batches():
        while True:
            drawn.append(1)
            yield torch.randn(4, 3)

    loop = TrainingLoop(loss, optimizer, Schedule.constant(0.1), steps=6, save=lambda: saved.append(loop.step), save_every=2)
    loop.run(batches())
    assert saved == [2, 4] and len(drawn) == 6


def test_a_stop_signal_saves_then_raises_with_the_step():
    model, optimizer, loss, batches = regression()
    saved = []

    def signal_at_three(batch):
        if loop.step == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return loss(batch)

    loop = TrainingLoop(signal_at_three, optimizer, Schedule.constant(0.1), steps=10, save=lambda: saved.append(loop.step),
                        what="toy training")  # fmt: skip
    with StopRequests() as stops, pytest.raises(Stopped, match="toy training at step 3 of 10 stopped by SIGTERM"):
        loop.run(batches(), stops)
    assert saved == [3]


def test_a_time_budget_ends_the_run_early():
    model, optimizer, loss, batches = regression()
    loop = TrainingLoop(loss, optimizer, Schedule.constant(0.1), steps=10**7, max_minutes=1e-5)
    assert loop.run(batches()) == "time_budget" and 0 < loop.step < 10**7


def test_a_non_finite_loss_is_an_error_that_names_the_step():
    model, optimizer, loss, batches = regression()

    def exploding(batch):
        value, stats = loss(batch)
        return value * math.inf, stats

    loop = TrainingLoop(exploding, optimizer, Schedule.constant(0.1), steps=4, log_every=2, what="toy training")
    with pytest.raises(FloatingPointError, match="toy training: the loss became (inf|nan) by step 2"):
        loop.run(batches())


def test_metrics_store_nan_as_null_and_start_from_the_history(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text('{"step": 1}\n{"step": 2}\n{"step": 3}\n')
    metrics = Metrics(path, [{"step": 1}])  # a run resumed from its step-1 checkpoint drops what came after it
    metrics.log({"step": 2, "gain": float("nan")})
    assert [json.loads(line) for line in path.read_text().splitlines()] == [{"step": 1}, {"step": 2, "gain": None}]


@pytest.mark.parametrize("saved_world_size", [1, 2])
def test_resumed_streams_continue_in_the_same_world_and_reseed_with_the_step_in_another(tmp_path, saved_world_size):
    model, optimizer, loss, batches = regression()
    loop = TrainingLoop(loss, optimizer, Schedule.constant(0.1), steps=3)
    loop.run(batches())
    state = {"step": 3, "history": []}
    checkpoint_run(tmp_path, lambda folder: save_file({"w": model.weight.detach()}, str(folder / ckpt.MODEL_WEIGHTS)),
                   optimizer, DistContext(), state)  # fmt: skip
    after_save = torch.rand(4)  # what the saved streams draw next
    saved, tensors = ckpt.read_checkpoint(tmp_path)
    assert saved["world_size"] == 1 and (tmp_path / "training_curve.png").is_file()
    saved["world_size"] = saved_world_size
    resume_run(tmp_path, saved, tensors, optimizer, DistContext(), seed=7)
    drawn = torch.rand(4)
    if saved_world_size == 1:
        assert torch.equal(drawn, after_save)
    else:
        seed_rank(7, 0, 3)
        assert torch.equal(drawn, torch.rand(4))
        seed_rank(7, 0, 0)
        assert not torch.equal(drawn, torch.rand(4))  # not step 0's order
