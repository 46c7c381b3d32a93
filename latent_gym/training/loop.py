"""The one training loop of LAM, policy, decoder and behaviour-cloning training.

A training supplies batches and a loss; :class:`TrainingLoop` does the rest: the learning rate of
every parameter group from a :class:`Schedule` (a pure function of the step, so a resumed run is
exact), the optimizer step with gradient clipping, statistics averaged over ``log_every`` steps
into a :class:`Metrics` sink (its history, and ``metrics.jsonl`` on the main process), a tqdm bar,
periodic checkpoints, and stops (:class:`~latent_gym.stops.StopRequests`, a time budget) agreed by
every DDP rank. :func:`checkpoint_run` and :func:`resume_run` keep and restore the optimizer and
every rank's RNG streams in the checkpoint format of :mod:`latent_gym.training.trainer_state`;
:func:`seed_rank` gives each rank, and each resume in another world size, its own streams.
"""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from latent_gym.stops import StopRequests
from latent_gym.tracking import Tracker, open_tracker
from latent_gym.training import trainer_state as ckpt
from latent_gym.training.distributed import DistContext, any_rank_true, barrier, gather_to_main, sum_across_ranks

METRICS_FILE = "metrics.jsonl"
CURVE_FILE = "training_curve.png"


def cosine_lr(peak: float, step: int, steps: int, warmup_steps: int, min_lr_ratio: float) -> float:
    """Linear warm-up to ``peak``, then cosine decay to ``min_lr_ratio * peak`` at ``steps``."""
    if step < warmup_steps:
        return peak * (step + 1) / warmup_steps
    span = max(steps - warmup_steps, 1)
    progress = min((step - warmup_steps) / span, 1.0)
    return peak * (min_lr_ratio + (1 - min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress)))


@dataclass(frozen=True)
class Schedule:
    """The learning rate of each parameter group at a step: linear warm-up to its peak, then
    cosine decay to ``min_lr_ratio`` of it at ``steps`` (or, without ``cosine``, the peak)."""

    peaks: tuple[float, ...]
    """Peak learning rate of each parameter group, in the optimizer's order."""
    steps: int = 1
    """Step at which the cosine reaches its floor."""
    warmup_steps: int = 0
    min_lr_ratio: float = 1.0
    cosine: bool = True

    @classmethod
    def constant(cls, lr: float) -> Schedule:
        return cls((float(lr),), cosine=False)

    def __call__(self, step: int) -> list[float]:
        if not self.cosine and step >= self.warmup_steps:
            return list(self.peaks)
        return [cosine_lr(peak, step, self.steps, self.warmup_steps, self.min_lr_ratio) for peak in self.peaks]


def optimizer_parameters(optimizer: torch.optim.Optimizer) -> list[torch.Tensor]:
    """Every parameter the optimizer updates, in param_groups order (what gradient clipping sees)."""
    return [p for group in optimizer.param_groups for p in group["params"]]


def optimizer_step(
    forward: Callable,
    optimizer: torch.optim.Optimizer,
    lr: float | list[float],
    grad_clip: float,
    batch,
    clip_params: list[torch.Tensor] | None = None,
) -> dict[str, torch.Tensor]:
    """One step on ``forward(batch) -> (loss, stats)``; returns the detached loss and its statistics.

    ``lr``: one learning rate for every parameter group, or one per group. ``grad_clip``: the
    global gradient norm bound (0: none). ``clip_params``: optimizer_parameters(optimizer), built
    once by the caller; None builds it.
    """
    rates = lr if isinstance(lr, (list, tuple)) else [lr] * len(optimizer.param_groups)
    for group, rate in zip(optimizer.param_groups, rates):
        group["lr"] = rate
    loss, stats = forward(batch)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if grad_clip > 0:
        params = optimizer_parameters(optimizer) if clip_params is None else clip_params
        torch.nn.utils.clip_grad_norm_(params, grad_clip)
    optimizer.step()
    return {"loss": loss.detach(), **stats}


def seed_everything(seed: int) -> None:
    """Seed torch, numpy and Python's RNGs."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


def seed_rank(seed: int, rank: int, step: int = 0) -> None:
    """Seed one training process: its own streams per rank, and per step for a run resumed in
    another world size (whose saved streams cannot be replayed; the step keeps it off step 0's order)."""
    seed_everything(seed + 1_000 * rank + step)


def match_parameter_layouts(optimizer: torch.optim.Optimizer) -> None:
    """Give restored moment tensors their parameter's memory layout (checkpoints store them
    contiguous; channels-last conv weights would otherwise resume on a slower, mixed-stride
    optimizer path than the uninterrupted run). Values are unchanged."""
    for group in optimizer.param_groups:
        for parameter in group["params"]:
            for key, value in optimizer.state.get(parameter, {}).items():
                if isinstance(value, torch.Tensor) and value.shape == parameter.shape and value.stride() != parameter.stride():
                    optimizer.state[parameter][key] = torch.empty_like(parameter, dtype=value.dtype).copy_(value)


def checkpoint_run(
    out: Path,
    save_model: Callable[[Path], None],
    optimizer: torch.optim.Optimizer,
    context: DistContext,
    state: dict,
    title: str = "",
) -> None:
    """Every rank calls it: rank 0 writes the checkpoint with every rank's RNG streams, the world
    size and ``state`` (which holds the run's ``history``), then its training curve."""
    from latent_gym.training.plots import plot_training_curve

    rng_states = gather_to_main(ckpt.capture_rng_state(), context)
    if context.is_main:
        ckpt.save_checkpoint(out, save_model, optimizer, rng_states, {**state, "world_size": context.world_size})
        plot_training_curve(state["history"], Path(out) / CURVE_FILE, title=title)
    barrier(context)


def resume_run(out: Path, state: dict, tensors: dict, optimizer: torch.optim.Optimizer, context: DistContext, seed: int) -> None:
    """Restore the optimizer of a checkpoint read with ``read_checkpoint`` and this rank's RNG
    streams. Streams saved in another world size cannot be replayed: the rank is reseeded with the
    checkpoint's step (:func:`seed_rank`), so it does not replay step 0's order either."""
    try:
        optimizer.load_state_dict(ckpt.optimizer_state_join(tensors, state["optimizer"]))
    except (KeyError, ValueError, RuntimeError) as error:
        raise ckpt.CheckpointError(f"corrupt checkpoint: optimizer state in {out} does not fit this model ({error})") from error
    match_parameter_layouts(optimizer)
    same_world = state.get("world_size") == context.world_size
    rng = ckpt.rng_state_of_rank(state, tensors, context.rank) if same_world else None
    if rng is not None:
        ckpt.restore_rng_state(*rng)
    else:
        seed_rank(seed, context.rank, int(state["step"]))


class Metrics:
    """The records of a run: kept in :attr:`history` and, given a ``path``, appended to that
    JSON-lines file (which starts as the history, so a resumed run drops what came after its
    checkpoint); a ``tracker`` (:mod:`latent_gym.tracking`) gets every new record too."""

    def __init__(self, path: Path | None = None, history: Iterable[dict] = (), tracker: Tracker | None = None):
        self.path, self.history, self.tracker = None if path is None else Path(path), list(history), tracker
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            ckpt.write_metrics_history(self.path, self.history)

    @classmethod
    def of_run(cls, out: Path, history: Iterable[dict], context: DistContext, log: str = "none", **tracking: Any) -> Metrics:
        """The sink of a run writing into ``out``: its metrics.jsonl and the ``log`` tracker
        (``name``, ``group``, ``tags``, ``config`` for W&B), written by the main process only."""
        if not context.is_main:
            return cls(None, history)
        return cls(Path(out) / METRICS_FILE, history, open_tracker(log, out, **tracking))

    def close(self) -> None:
        """Close the tracker (metrics.jsonl needs nothing)."""
        if self.tracker is not None:
            self.tracker.close()
            self.tracker = None

    def log(self, record: dict) -> dict:
        # NaN (an undefined metric) is not JSON: store it as null.
        record = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in record.items()}
        self.history.append(record)
        if self.path is not None:
            with open(self.path, "a") as handle:
                handle.write(json.dumps(record) + "\n")
        if self.tracker is not None:
            self.tracker.log(record)
        return record


class TrainingLoop:
    """Optimizer steps of ``forward(batch) -> (loss, stats)`` from ``step`` up to ``steps``.

    ``forward`` is the training's loss (an nn.Module, DDP-wrapped under torchrun, or any callable);
    its statistics are scalar tensors. Every ``log_every`` steps (and at the last) their means over
    the window, combined across ranks, become a ``train`` record of ``metrics`` with the step, the
    learning rates (``lr``, or ``lr_<group name>`` for named parameter groups), elapsed seconds and
    samples per second; ``record(step)`` adds fields of the training's own. ``save()`` runs every
    ``save_every`` steps before the last, and when a stop signal arrives, before
    ``stops.stop("<what> at step N of M")`` is raised. ``step_fn`` is the optimizer step (a
    training passes its module's name, the seam where tests stop a run at a chosen step).
    """

    def __init__(
        self,
        forward: Callable,
        optimizer: torch.optim.Optimizer,
        schedule: Schedule,
        *,
        steps: int,
        step: int = 0,
        grad_clip: float = 0.0,
        context: DistContext | None = None,
        metrics: Metrics | None = None,
        log_every: int = 0,
        samples_per_step: int = 0,
        record: Callable[[int], dict] | None = None,
        progress: str | None = None,
        save: Callable[[], None] | None = None,
        save_every: int = 0,
        what: str = "training",
        max_minutes: float = 0.0,
        seconds_before: float = 0.0,
        step_fn: Callable = optimizer_step,
    ):
        self.forward, self.optimizer, self.schedule = forward, optimizer, schedule
        self.steps, self.step, self.grad_clip = steps, step, grad_clip
        self.context = context or DistContext()
        self.metrics = metrics if metrics is not None else Metrics()
        self.log_every, self.samples_per_step, self.record = log_every, samples_per_step, record
        self.progress, self.save, self.save_every = progress, save, save_every
        self.what, self.max_minutes, self.seconds_before, self.step_fn = what, max_minutes, seconds_before, step_fn
        self.clip_params = optimizer_parameters(optimizer)
        self.started = time.perf_counter()
        self._bar = None
        self._postfix: dict[str, str] = {}
        self._window: dict[str, torch.Tensor] = {}
        self._window_steps, self._window_start = 0, self.started

    @property
    def history(self) -> list[dict]:
        return self.metrics.history

    def elapsed_s(self) -> float:
        """Training seconds, including those before a resume."""
        return self.seconds_before + time.perf_counter() - self.started

    def note(self, **values: str) -> None:
        """Show ``values`` beside the progress bar (kept until replaced)."""
        self._postfix.update(values)
        if self._bar is not None:
            self._bar.set_postfix(self._postfix)

    def run(
        self,
        batches: Iterable,
        stops: StopRequests | None = None,
        after_step: Callable[[int], None] | None = None,
    ) -> str:
        """Train on ``batches`` (None from one: a stop signal broke it) up to ``steps``; returns
        'completed' or 'time_budget'. ``after_step(step)`` runs after each step's logging (a
        training's own validation); a stop signal saves and raises :class:`~latent_gym.stops.Stopped`."""
        self.started = self._window_start = time.perf_counter()
        if self.progress and self.context.is_main:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.steps, initial=self.step, desc=self.progress, unit="step", dynamic_ncols=True)
        try:
            reason = self._steps(iter(batches), stops, after_step)
        finally:
            if self._bar is not None:
                self._bar.close()
                self._bar = None
        if reason.startswith("signal"):
            if self.save is not None:
                self.save()
            raise stops.stop(f"{self.what} at step {self.step} of {self.steps}")
        return reason

    def _steps(self, batches, stops: StopRequests | None, after_step) -> str:
        while self.step < self.steps:  # no batch is drawn past the last step (its RNG draws would move the saved streams)
            batch = next(batches, None)
            if batch is None:
                if stops is not None and stops.signal_name:
                    return f"signal:{stops.signal_name}"
                raise ValueError(f"{self.what}: the batches ran out at step {self.step} of {self.steps}")
            self._train_step(batch)
            if after_step is not None:
                after_step(self.step)
            if self.save is not None and self.save_every and self.step % self.save_every == 0 and self.step < self.steps:
                self.save()
            reason = self._stop_requested(stops)
            if reason:
                return reason
        return "completed"

    def _train_step(self, batch) -> None:
        rates = self.schedule(self.step)
        stats = self.step_fn(self.forward, self.optimizer, rates, self.grad_clip, batch, self.clip_params)
        self.step += 1
        if self.log_every:
            # Summed on the device as float64: one host copy per window, not one per step.
            for name, value in stats.items():
                self._window[name] = self._window[name] + value.double() if name in self._window else value.double()
            self._window_steps += 1
            if self.step % self.log_every == 0 or self.step == self.steps:
                self._log_window(rates)
        if self._bar is not None:
            self._bar.update(1)

    def _log_window(self, rates: list[float]) -> None:
        context = self.context
        seconds = time.perf_counter() - self._window_start
        sums = torch.stack(list(self._window.values())).tolist()
        means = {name: total / self._window_steps for name, total in zip(self._window, sums)}
        # Alone, sum_across_ranks copies and v / 1 is exact: means are unchanged.
        means = {k: v / context.world_size for k, v in sum_across_ranks(means, context).items()}
        if not math.isfinite(means["loss"]):
            raise FloatingPointError(
                f"{self.what}: the loss became {means['loss']} by step {self.step} "
                f"(lr={', '.join(f'{rate:g}' for rate in rates)}); window stats {means}; lower the learning rate or check the data"
            )
        groups = self.optimizer.param_groups
        named = len(groups) > 1 or "name" in groups[0]
        learning_rates = {
            f"lr_{group.get('name', index)}" if named else "lr": rate for index, (group, rate) in enumerate(zip(groups, rates))
        }
        self.metrics.log(
            {
                "split": "train",
                "step": self.step,
                **(self.record(self.step) if self.record is not None else {}),
                **learning_rates,
                "elapsed_s": self.elapsed_s(),
                "samples_per_s": self._window_steps * self.samples_per_step / max(seconds, 1e-9),
                **means,
            }
        )
        self.note(loss=f"{means['loss']:.4g}")
        self._window, self._window_steps, self._window_start = {}, 0, time.perf_counter()

    def _stop_requested(self, stops: StopRequests | None) -> str | None:
        """'signal:<NAME>' or 'time_budget' once any rank must stop, else None."""
        if stops is None and not self.max_minutes:
            return None
        out_of_time = self.max_minutes > 0 and time.perf_counter() - self.started > self.max_minutes * 60
        signalled, out_of_time = any_rank_true([bool(stops and stops.signal_name), out_of_time], self.context)
        if signalled:
            return f"signal:{(stops and stops.signal_name) or 'on another rank'}"
        return "time_budget" if out_of_time else None
