"""The LAM training loop: AdamW, periodic validation, checkpoints, resume, DDP, stop signals."""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from latent_gym.stops import StopRequests
from latent_gym.training import checkpointing as ckpt
from latent_gym.training.config import TrainConfig, changed_fields
from latent_gym.training.data_loading import (
    ResumableDistributedSampler,
    batches_per_epoch,
    loader_seed,
    make_train_loader,
    prepare_batch,
)
from latent_gym.training.distributed import (
    DistContext,
    any_rank_true,
    barrier,
    gather_to_main,
    setup_distributed,
    sum_across_ranks,
    teardown_distributed,
)
from latent_gym.training.objective import LossFunction, TrainingObjective
from latent_gym.training.plots import plot_training_curve
from latent_gym.training.validation import validate, validation_subset

METRICS_FILE = "metrics.jsonl"
CURVE_FILE = "training_curve.png"


def _match_parameter_layouts(optimizer) -> None:
    """Give restored moment tensors their parameter's memory layout (checkpoints store them
    contiguous; channels-last conv weights would otherwise resume on a slower, mixed-stride
    optimizer path than the uninterrupted run). Values are unchanged."""
    for group in optimizer.param_groups:
        for parameter in group["params"]:
            for key, value in optimizer.state.get(parameter, {}).items():
                if isinstance(value, torch.Tensor) and value.shape == parameter.shape and value.stride() != parameter.stride():
                    optimizer.state[parameter][key] = torch.empty_like(parameter, dtype=value.dtype).copy_(value)


@dataclass
class Components:
    """The pieces the trainer builds on; defaults are the real latent_gym ones.

    Swapping them (for example for a stand-in model) is an extension point, not a requirement.
    """

    make_dataset: Callable | None = None
    """(path, offsets, split, val_fraction, seed) -> frame-pair Dataset; default FramePairDataset."""
    build_model: Callable | None = None
    """LAMConfig -> nn.Module; default latent_gym.lam.build."""
    save_model: Callable | None = None
    """(model, folder, extra) -> None; default latent_gym.lam.save (extra goes to config.json)."""
    load_model: Callable | None = None
    """folder -> nn.Module; default latent_gym.lam.load."""
    compute_loss: LossFunction | None = None
    """(model, batch) -> (loss, stats) with scalar-tensor stats; default model.compute_loss(obs, next_obs)."""

    def resolved(self) -> Components:
        import latent_gym.lam as lam

        def make_dataset(path, offsets, split, val_fraction, seed):
            from latent_gym.data import FramePairDataset

            return FramePairDataset(path, offsets=offsets, split=split, val_fraction=val_fraction, seed=seed)

        return Components(
            make_dataset=self.make_dataset or make_dataset,
            build_model=self.build_model or lam.build,
            save_model=self.save_model or lam.save,
            load_model=self.load_model or lam.load,
            compute_loss=self.compute_loss,
        )


@dataclass
class TrainResult:
    """What a finished (or stopped) run produced."""

    step: int
    """Optimizer steps done in total (including those before a resume)."""
    stop_reason: str
    """'completed' or 'time_budget' (a stop signal raises :class:`~latent_gym.stops.Stopped` once the checkpoint is saved)."""
    out: Path
    """Checkpoint folder (also holds metrics.jsonl and training_curve.png)."""
    final_validation: dict = field(default_factory=dict)
    """Validation metrics at the last step."""
    history: list = field(default_factory=list)
    """Every logged record, train and val, in order."""


def learning_rate(config: TrainConfig, step: int) -> float:
    """Warmup then constant or cosine decay; a pure function of the step, so resume is exact."""
    if config.lr_schedule == "constant" and step >= config.warmup_steps:
        return config.lr
    return cosine_lr(config.lr, step, config.steps, config.warmup_steps, config.min_lr_ratio)


def cosine_lr(peak: float, step: int, steps: int, warmup_steps: int, min_lr_ratio: float) -> float:
    """Linear warm-up to ``peak``, then cosine decay to ``min_lr_ratio * peak`` at ``steps``."""
    if step < warmup_steps:
        return peak * (step + 1) / warmup_steps
    span = max(steps - warmup_steps, 1)
    progress = min((step - warmup_steps) / span, 1.0)
    return peak * (min_lr_ratio + (1 - min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress)))


def optimizer_parameters(optimizer: torch.optim.Optimizer) -> list[torch.Tensor]:
    """Every parameter the optimizer updates, in param_groups order (what gradient clipping sees)."""
    return [p for group in optimizer.param_groups for p in group["params"]]


def optimizer_step(
    forward: nn.Module,
    optimizer: torch.optim.Optimizer,
    lr: float | list[float],
    grad_clip: float,
    batch: dict,
    clip_params: list[torch.Tensor] | None = None,
) -> dict[str, torch.Tensor]:
    """One AdamW step on the objective; returns the detached loss and its statistics.

    ``lr``: one learning rate for every parameter group, or one per group.

    ``clip_params``: optimizer_parameters(optimizer), built once by the caller; None builds it.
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


@dataclass
class _Run:
    """The state of one training run, shared by the Trainer's loop methods."""

    context: DistContext
    lam_config: object
    model: nn.Module
    optimizer: torch.optim.Optimizer
    objective: TrainingObjective
    """The module whose forward is the loss (validation calls it directly)."""
    forward: nn.Module
    """``objective``, or its DistributedDataParallel wrapper under torchrun."""
    per_rank_batch: int
    step: int
    history: list
    seconds_before: float
    """Training seconds of the run before it was resumed."""
    clip_params: list
    sampler: ResumableDistributedSampler | None = None
    loader: object = None
    epoch_batches: int = 0
    val_subset: object = None
    progress: object = None
    started: float = 0.0
    window: dict = field(default_factory=dict)
    """Statistic name -> tensor sum over the steps since the last train record."""
    window_steps: int = 0
    window_start: float = 0.0

    def elapsed_s(self) -> float:
        return self.seconds_before + time.perf_counter() - self.started


class Trainer:
    """Train one LAM; call :meth:`fit`. Works alone or under torchrun with no change."""

    def __init__(self, train_config: TrainConfig, lam_config, components: Components | None = None):
        """``lam_config``: a LAMConfig, or a dict of LAMConfig fields; a dict without
        ``image_size`` takes the dataset's image size."""
        self.config = train_config
        self.lam_config_input = lam_config
        self.components = (components or Components()).resolved()

    # -- setup ------------------------------------------------------------------------------
    def _check_output_folder(self) -> dict | None:
        out = self.config.out_path
        if self.config.resume:
            state, tensors = ckpt.read_checkpoint(out)
            saved = TrainConfig.from_dict(state["train_config"])
            conflicts = changed_fields(saved, self.config)
            if conflicts:
                details = ", ".join(f"{k}: saved {a!r}, now {b!r}" for k, (a, b) in conflicts.items())
                raise ValueError(
                    f"cannot resume {out}: the run's settings changed ({details}); "
                    "resume with the saved values or train into a new --out"
                )
            return {"state": state, "tensors": tensors}
        if ckpt.has_checkpoint(out):
            raise ValueError(
                f"{out} already holds a checkpoint; pass resume=True (--resume) to continue it, or choose another output folder"
            )
        return None

    def _resolve_lam_config(self, dataset):
        given = self.lam_config_input
        if isinstance(given, dict):
            from latent_gym.lam import LAMConfig

            given = dict(given)
            given.setdefault("image_size", int(dataset.image_size))
            return LAMConfig.from_dict(given)
        return given

    def _load_datasets(self):
        cfg = self.config
        if not cfg.data:
            raise ValueError("TrainConfig.data (the dataset path) must be set")
        if not Path(cfg.data).exists():
            raise FileNotFoundError(
                f"dataset path {cfg.data!r} does not exist; record one with `latent-gym collect --env ENV_ID --episodes N --out {cfg.data}`"
            )
        make = self.components.make_dataset
        train = make(cfg.data, cfg.offsets, "train", cfg.val_fraction, cfg.seed)
        val = make(cfg.data, cfg.val_offsets, "val", cfg.val_fraction, cfg.seed)
        if len(val) == 0:
            raise ValueError(
                f"dataset {cfg.data!r} has no validation pairs with val_fraction="
                f"{cfg.val_fraction!r}; record more episodes or raise val_fraction"
            )
        return train, val

    # -- running ----------------------------------------------------------------------------
    def fit(self) -> TrainResult:
        cfg = self.config
        threads_before = torch.get_num_threads()
        if cfg.num_threads:
            torch.set_num_threads(cfg.num_threads)
        context = setup_distributed(cfg.device)
        try:
            with StopRequests() as stops:
                return self._fit(context, stops)
        finally:
            teardown_distributed(context)
            torch.set_num_threads(threads_before)

    def _fit(self, context: DistContext, stops: StopRequests) -> TrainResult:
        run = self._start_run(context)
        finished = next((r for r in reversed(run.history) if r["split"] == "val" and r["step"] == self.config.steps), None)
        if run.step >= self.config.steps and finished is not None:
            # A finished run resumed: nothing to train, and nothing rewritten (other processes may read it).
            if run.progress is not None:
                run.progress.close()
            final_validation = {k: v for k, v in finished.items() if k not in ("split", "step")}
            return TrainResult(step=run.step, stop_reason="completed", out=self.config.out_path,
                               final_validation=final_validation, history=run.history)  # fmt: skip
        try:
            stop_reason = self._train(run, stops)
        finally:
            if run.progress is not None:
                run.progress.close()
        if stop_reason.startswith("signal"):
            self._save(run)
            raise stops.stop(f"LAM training at step {run.step} of {self.config.steps}")
        final_validation = self._validate(run)
        self._save(run)
        return TrainResult(
            step=run.step,
            stop_reason=stop_reason,
            out=self.config.out_path,
            final_validation=final_validation,
            history=run.history,
        )

    # -- setup of one run ---------------------------------------------------------------------
    def _start_run(self, context: DistContext) -> _Run:
        """Check the output folder, load the data, build (or restore) model and optimizer."""
        cfg = self.config
        if cfg.batch_size % context.world_size:
            raise ValueError(f"batch_size={cfg.batch_size!r} is not divisible by the {context.world_size} training processes")
        per_rank_batch = cfg.batch_size // context.world_size
        resume = self._check_output_folder()
        train_set, val_set = self._load_datasets()
        lam_config = self._resolve_lam_config(train_set)
        if resume:
            self._check_resumed_model_config(resume["state"], lam_config)
        run = self._build_model(context, lam_config, resume, per_rank_batch)
        self._attach_data(run, train_set, val_set)
        if context.is_main:
            cfg.out_path.mkdir(parents=True, exist_ok=True)
            ckpt.write_metrics_history(cfg.out_path / METRICS_FILE, run.history)
            if cfg.progress:
                from tqdm.auto import tqdm

                run.progress = tqdm(total=cfg.steps, initial=run.step, desc="train-lam", dynamic_ncols=True)
        return run

    def _check_resumed_model_config(self, state: dict, lam_config) -> None:
        saved = state.get("lam_config")
        if saved is not None:
            saved = type(lam_config).from_dict(saved).to_dict()  # a run saved by an older version reads as now
        if saved not in (None, lam_config.to_dict()):
            diff = {k: (saved.get(k), v) for k, v in lam_config.to_dict().items() if saved.get(k) != v}
            raise ValueError(f"cannot resume {self.config.out_path}: the model config changed {diff} (saved, now)")

    def _build_model(self, context: DistContext, lam_config, resume: dict | None, per_rank_batch: int) -> _Run:
        """Model, optimizer and loss module, seeded, or restored from ``resume``."""
        cfg, parts = self.config, self.components
        seed_everything(cfg.seed)
        model = parts.build_model(lam_config).to(context.device)
        optimizer = torch.optim.AdamW(
            [p for p in model.parameters() if p.requires_grad], lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay
        )
        if context.is_distributed:
            seed_rank(cfg.seed, context.rank)
        step, history, seconds_before = 0, [], 0.0
        if resume:
            step, history = self._restore(resume, model, optimizer, context)
            seconds_before = float(resume["state"].get("train_seconds", 0.0))
        objective = TrainingObjective(model, parts.compute_loss)
        forward = objective
        if context.is_distributed:
            from torch.nn.parallel import DistributedDataParallel

            forward = DistributedDataParallel(
                objective,
                device_ids=[context.device.index] if context.device.type == "cuda" else None,
                find_unused_parameters=cfg.find_unused_parameters,
            )
        return _Run(
            context=context,
            lam_config=lam_config,
            model=model,
            optimizer=optimizer,
            objective=objective,
            forward=forward,
            per_rank_batch=per_rank_batch,
            step=step,
            history=history,
            seconds_before=seconds_before,
            clip_params=optimizer_parameters(optimizer),
        )  # load_state_dict keeps the same tensors

    def _attach_data(self, run: _Run, train_set, val_set) -> None:
        """This rank's resumable training loader and validation subset."""
        cfg, context, per_rank_batch = self.config, run.context, run.per_rank_batch
        run.sampler = ResumableDistributedSampler(train_set, context, seed=cfg.seed)
        run.loader = make_train_loader(train_set, run.sampler, per_rank_batch, cfg.num_workers, context.device)
        run.epoch_batches = batches_per_epoch(run.sampler, per_rank_batch)
        if run.epoch_batches == 0:
            raise ValueError(
                f"the training split has {len(train_set)} frame pairs, fewer than one "
                f"batch of {per_rank_batch} per process; lower batch_size or record more"
            )
        if min(cfg.val_samples, len(val_set)) < context.world_size:
            raise ValueError(
                f"{min(cfg.val_samples, len(val_set))} validation pairs cannot be shared "
                f"by {context.world_size} processes; raise val_samples or val_fraction"
            )
        run.val_subset = validation_subset(val_set, cfg.val_samples, cfg.seed, context)

    # -- the loop -----------------------------------------------------------------------------
    def _train(self, run: _Run, stops: StopRequests) -> str:
        """Optimizer steps until cfg.steps, a stop signal or the time budget; the stop reason."""
        cfg = self.config
        run.model.train()
        run.started = run.window_start = time.perf_counter()
        while run.step < cfg.steps:
            epoch = run.step // run.epoch_batches
            for batch in self._epoch_batches(run, epoch, stops):
                if batch is None:  # a Ctrl-C reached the DataLoader workers first
                    return f"signal:{stops.signal_name}"
                lr = learning_rate(cfg, run.step)
                self._train_step(run, batch, lr)
                if run.step % cfg.log_every == 0 or run.step == cfg.steps:
                    self._log_train_window(run, epoch, lr)
                if run.progress is not None:
                    run.progress.update(1)
                if cfg.val_every and run.step % cfg.val_every == 0 and run.step < cfg.steps:
                    self._validate(run)
                if cfg.save_every and run.step % cfg.save_every == 0 and run.step < cfg.steps:
                    self._save(run)
                stop_reason = self._stop_requested(run, stops)
                if stop_reason:
                    return stop_reason
                if run.step >= cfg.steps:
                    break
        return "completed"

    def _epoch_batches(self, run: _Run, epoch: int, stops: StopRequests):
        """This rank's batches of ``epoch`` from the current step on (resumes mid-epoch exactly);
        yields None when the loader fails because of a stop signal."""
        cfg, context = self.config, run.context
        run.sampler.set_epoch(epoch)
        run.sampler.set_start_index(run.step % run.epoch_batches * run.per_rank_batch)
        run.loader.generator.manual_seed(loader_seed(cfg.seed, epoch, context.rank))
        batches = iter(run.loader)
        while True:
            try:
                batch = next(batches)
            except StopIteration:
                return
            except Exception:
                if stops.signal_name:
                    yield None
                    return
                raise
            yield prepare_batch(batch, context.device, run.lam_config.image_size)

    def _train_step(self, run: _Run, batch: dict, lr: float) -> None:
        """One optimizer step; its statistics are summed as tensors into the log window."""
        stats = optimizer_step(run.forward, run.optimizer, lr, self.config.grad_clip, batch, run.clip_params)
        run.step += 1
        run.window_steps += 1
        for name, value in stats.items():
            run.window[name] = run.window.get(name, 0.0) + value.float()

    def _log_train_window(self, run: _Run, epoch: int, lr: float) -> None:
        """Turn the window's summed statistics into means (once per log interval) and log them."""
        cfg, context = self.config, run.context
        seconds = time.perf_counter() - run.window_start
        # One device-to-host copy for the whole window, not one per statistic.
        sums = torch.stack([value.to(context.device) for value in run.window.values()]).tolist()
        means = {name: total / run.window_steps for name, total in zip(run.window, sums)}
        # Alone, sum_across_ranks copies and v / 1 is exact: means are unchanged.
        means = {k: v / context.world_size for k, v in sum_across_ranks(means, context).items()}
        if not math.isfinite(means["loss"]):
            raise FloatingPointError(
                f"training loss became {means['loss']} by step {run.step} (lr={lr:g}); "
                f"window stats {means}; lower --lr or check the data"
            )
        self._log(
            run,
            {
                "split": "train",
                "step": run.step,
                "epoch": epoch,
                "lr": lr,
                "elapsed_s": run.elapsed_s(),
                "samples_per_s": run.window_steps * cfg.batch_size / max(seconds, 1e-9),
                **means,
            },
        )
        if run.progress is not None:
            run.progress.set_postfix(loss=f"{means['loss']:.4g}")
        run.window, run.window_steps, run.window_start = {}, 0, time.perf_counter()

    def _stop_requested(self, run: _Run, stops: StopRequests) -> str | None:
        """'signal:<NAME>' or 'time_budget' once any rank must stop, else None."""
        cfg = self.config
        out_of_time = cfg.max_minutes > 0 and time.perf_counter() - run.started > cfg.max_minutes * 60
        signalled, out_of_time = any_rank_true([bool(stops.signal_name), out_of_time], run.context)
        if signalled:
            return f"signal:{stops.signal_name or 'on another rank'}"
        return "time_budget" if out_of_time else None

    # -- validation, logging, checkpoints -----------------------------------------------------
    def _validate(self, run: _Run) -> dict:
        rng = ckpt.capture_rng_state()  # validation must not shift the training RNG stream
        results = validate(run.objective, run.val_subset, run.per_rank_batch, run.context, run.lam_config.image_size)
        ckpt.restore_rng_state(*rng)
        self._log(run, {"split": "val", "step": run.step, **results})
        return results

    def _log(self, run: _Run, record: dict) -> None:
        # NaN (an undefined metric) is not JSON: store it as null.
        record = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in record.items()}
        run.history.append(record)
        if run.context.is_main:
            with open(self.config.out_path / METRICS_FILE, "a") as handle:
                handle.write(json.dumps(record) + "\n")

    def _save(self, run: _Run) -> None:
        cfg, context, out = self.config, run.context, self.config.out_path
        rng_states = gather_to_main(ckpt.capture_rng_state(), context)
        if context.is_main:
            state = {
                "step": run.step,
                "train_seconds": run.elapsed_s(),
                "train_config": cfg.to_dict(),
                "lam_config": run.lam_config.to_dict(),
                "world_size": context.world_size,
                "history": run.history,
            }
            last_val = next((r for r in reversed(run.history) if r["split"] == "val"), None)
            extra = {"training": {"step": run.step, "validation": last_val}}
            ckpt.save_checkpoint(
                out, lambda folder: self.components.save_model(run.model, folder, extra), run.optimizer, rng_states, state
            )
            plot_training_curve(run.history, out / CURVE_FILE, title=_title(run.lam_config))
        barrier(context)

    def _restore(self, resume: dict, model: nn.Module, optimizer, context: DistContext):
        state, tensors = resume["state"], resume["tensors"]
        out = self.config.out_path
        try:
            loaded = self.components.load_model(out)
            model.load_state_dict(loaded.state_dict())
        except Exception as error:
            raise ckpt.CheckpointError(f"cannot restore the model from {out}: {error}") from error
        try:
            optimizer.load_state_dict(ckpt.optimizer_state_join(tensors, state["optimizer"]))
        except (KeyError, ValueError, RuntimeError) as error:
            raise ckpt.CheckpointError(
                f"corrupt checkpoint: optimizer state in {out} does not fit this model ({error})"
            ) from error
        _match_parameter_layouts(optimizer)
        rng = ckpt.rng_state_of_rank(state, tensors, context.rank)
        if rng is not None and state.get("world_size") == context.world_size:
            ckpt.restore_rng_state(*rng)
        else:  # a different process count cannot replay the old streams; stay seeded
            seed_rank(self.config.seed, context.rank, int(state["step"]))
        return int(state["step"]), list(state.get("history", []))


def _title(lam_config) -> str:
    return (
        f"{lam_config.paradigm} + {lam_config.regularizer} "
        f"(lambda={lam_config.effective_reg_weight:g}), d_z={lam_config.latent_dim}"
    )


def train(train_config: TrainConfig, lam_config, components: Components | None = None) -> TrainResult:
    """Train a LAM as ``latent-gym train-lam`` does; see :class:`TrainConfig`."""
    return Trainer(train_config, lam_config, components).fit()
