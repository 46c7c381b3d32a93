"""The LAM training loop: AdamW, periodic validation, checkpoints, resume, DDP, stop signals."""

from __future__ import annotations

import json
import math
import random
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from latent_gym.training import checkpointing as ckpt
from latent_gym.training.config import TrainConfig, changed_fields
from latent_gym.training.data_loading import (ResumableDistributedSampler, batches_per_epoch,
                                              loader_seed, make_train_loader, prepare_batch)
from latent_gym.training.distributed import (DistContext, any_rank_true, barrier, gather_to_main,
                                             setup_distributed, sum_across_ranks,
                                             teardown_distributed)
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
    """(model, batch) -> loss output; default model.compute_loss or latent_gym.lam.compute_loss."""

    def resolved(self) -> "Components":
        import latent_gym.lam as lam

        def make_dataset(path, offsets, split, val_fraction, seed):
            from latent_gym.data import FramePairDataset

            return FramePairDataset(path, offsets=offsets, split=split,
                                    val_fraction=val_fraction, seed=seed)

        return Components(make_dataset=self.make_dataset or make_dataset,
                          build_model=self.build_model or lam.build,
                          save_model=self.save_model or lam.save,
                          load_model=self.load_model or lam.load,
                          compute_loss=self.compute_loss)


@dataclass
class TrainResult:
    """What a finished (or stopped) run produced."""

    step: int
    """Optimizer steps done in total (including those before a resume)."""
    stop_reason: str
    """'completed', 'time_budget' or 'signal:<NAME>'."""
    out: Path
    """Checkpoint folder (also holds metrics.jsonl and training_curve.png)."""
    final_validation: dict = field(default_factory=dict)
    """Validation metrics at the last step (empty when stopped by a signal)."""
    history: list = field(default_factory=list)
    """Every logged record, train and val, in order."""


def learning_rate(config: TrainConfig, step: int) -> float:
    """Warmup then constant or cosine decay; a pure function of the step, so resume is exact."""
    if step < config.warmup_steps:
        return config.lr * (step + 1) / config.warmup_steps
    if config.lr_schedule == "constant":
        return config.lr
    span = max(config.steps - config.warmup_steps, 1)
    progress = min((step - config.warmup_steps) / span, 1.0)
    return config.lr * (config.min_lr_ratio + (1 - config.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress)))


def optimizer_parameters(optimizer: torch.optim.Optimizer) -> list[torch.Tensor]:
    """Every parameter the optimizer updates, in param_groups order (what gradient clipping sees)."""
    return [p for group in optimizer.param_groups for p in group["params"]]


def optimizer_step(forward: nn.Module, optimizer: torch.optim.Optimizer, lr: float,
                   grad_clip: float, batch: dict,
                   clip_params: list[torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """One AdamW step on the objective; returns the detached loss and its statistics.

    ``clip_params``: optimizer_parameters(optimizer), built once by the caller; None builds it.
    """
    for group in optimizer.param_groups:
        group["lr"] = lr
    loss, stats = forward(batch)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if grad_clip > 0:
        params = optimizer_parameters(optimizer) if clip_params is None else clip_params
        torch.nn.utils.clip_grad_norm_(params, grad_clip)
    optimizer.step()
    return {"loss": loss.detach(), **stats}


class StopRequests:
    """Turns the first SIGINT/SIGTERM into a flag so the loop can checkpoint before exiting;
    a second Ctrl-C interrupts at once."""

    def __init__(self):
        self.signal_name: str | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame):
        self.signal_name = signal.Signals(signum).name
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def __enter__(self) -> "StopRequests":
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)


def _seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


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
                raise ValueError(f"cannot resume {out}: the run's settings changed ({details}); "
                                 "resume with the saved values or train into a new --out")
            return {"state": state, "tensors": tensors}
        if ckpt.has_checkpoint(out):
            raise ValueError(f"{out} already holds a checkpoint; pass resume=True (--resume) to "
                             "continue it, or choose another output folder")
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
            raise FileNotFoundError(f"dataset path {cfg.data!r} does not exist "
                                    "(record one with `latent-gym collect --out PATH`)")
        make = self.components.make_dataset
        train = make(cfg.data, cfg.offsets, "train", cfg.val_fraction, cfg.seed)
        val = make(cfg.data, cfg.val_offsets, "val", cfg.val_fraction, cfg.seed)
        if len(val) == 0:
            raise ValueError(f"dataset {cfg.data!r} has no validation pairs with val_fraction="
                             f"{cfg.val_fraction!r}; record more episodes or raise val_fraction")
        return train, val

    # -- the loop ---------------------------------------------------------------------------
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
        cfg, parts = self.config, self.components
        out = cfg.out_path
        if cfg.batch_size % context.world_size:
            raise ValueError(f"batch_size={cfg.batch_size!r} is not divisible by the "
                             f"{context.world_size} training processes")
        per_rank_batch = cfg.batch_size // context.world_size
        resume = self._check_output_folder()
        train_set, val_set = self._load_datasets()
        lam_config = self._resolve_lam_config(train_set)
        if resume and resume["state"].get("lam_config") not in (None, lam_config.to_dict()):
            saved = resume["state"]["lam_config"]
            diff = {k: (saved.get(k), v) for k, v in lam_config.to_dict().items() if saved.get(k) != v}
            raise ValueError(f"cannot resume {out}: the model config changed {diff} (saved, now)")

        _seed_everything(cfg.seed)
        model = parts.build_model(lam_config).to(context.device)
        optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad],
                                      lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
        if context.is_distributed:
            _seed_everything(cfg.seed + 1_000 * context.rank)  # own noise per rank
        history: list[dict] = []
        step, seconds_before = 0, 0.0
        if resume:
            step, history = self._restore(resume, model, optimizer, context)
            seconds_before = float(resume["state"].get("train_seconds", 0.0))
        clip_params = optimizer_parameters(optimizer)  # load_state_dict keeps the same tensors

        objective = TrainingObjective(model, parts.compute_loss)
        forward = objective
        if context.is_distributed:
            from torch.nn.parallel import DistributedDataParallel

            forward = DistributedDataParallel(
                objective, device_ids=[context.device.index] if context.device.type == "cuda" else None,
                find_unused_parameters=cfg.find_unused_parameters)

        sampler = ResumableDistributedSampler(train_set, context, seed=cfg.seed)
        loader = make_train_loader(train_set, sampler, per_rank_batch, cfg.num_workers, context.device)
        epoch_batches = batches_per_epoch(sampler, per_rank_batch)
        if epoch_batches == 0:
            raise ValueError(f"the training split has {len(train_set)} frame pairs, fewer than one "
                             f"batch of {per_rank_batch} per process; lower batch_size or record more")
        if min(cfg.val_samples, len(val_set)) < context.world_size:
            raise ValueError(f"{min(cfg.val_samples, len(val_set))} validation pairs cannot be shared "
                             f"by {context.world_size} processes; raise val_samples or val_fraction")
        val_subset = validation_subset(val_set, cfg.val_samples, cfg.seed, context)

        if context.is_main:
            out.mkdir(parents=True, exist_ok=True)
            self._rewrite_metrics(out, history)
        progress = None
        if context.is_main and cfg.progress:
            from tqdm.auto import tqdm

            progress = tqdm(total=cfg.steps, initial=step, desc="train-lam", dynamic_ncols=True)

        def log(record: dict) -> None:
            # NaN (an undefined metric) is not JSON: store it as null.
            record = {k: None if isinstance(v, float) and not math.isfinite(v) else v
                      for k, v in record.items()}
            history.append(record)
            if context.is_main:
                with open(out / METRICS_FILE, "a") as handle:
                    handle.write(json.dumps(record) + "\n")

        def run_validation() -> dict:
            rng = ckpt.capture_rng_state()  # validation must not shift the training RNG stream
            results = validate(objective, val_subset, per_rank_batch, context, lam_config.image_size)
            ckpt.restore_rng_state(*rng)
            log({"split": "val", "step": step, **results})
            return results

        def save() -> None:
            rng_states = gather_to_main(ckpt.capture_rng_state(), context)
            if context.is_main:
                state = {"step": step, "train_seconds": seconds_before + time.perf_counter() - started,
                         "train_config": cfg.to_dict(),
                         "lam_config": lam_config.to_dict(), "world_size": context.world_size,
                         "history": history}
                last_val = next((r for r in reversed(history) if r["split"] == "val"), None)
                extra = {"training": {"step": step, "validation": last_val}}
                ckpt.save_checkpoint(out, lambda folder: parts.save_model(model, folder, extra),
                                     optimizer, rng_states, state)
                plot_training_curve(history, out / CURVE_FILE, title=_title(lam_config))
            barrier(context)

        model.train()
        window: dict[str, torch.Tensor] = {}
        window_steps, window_start = 0, time.perf_counter()
        started = time.perf_counter()
        stop_reason, final_validation = "completed", {}
        while step < cfg.steps and stop_reason == "completed":
            epoch, position = divmod(step, epoch_batches)
            sampler.set_epoch(epoch)
            sampler.set_start_index(position * per_rank_batch)
            loader.generator.manual_seed(loader_seed(cfg.seed, epoch, context.rank))
            batches = iter(loader)
            while step < cfg.steps:
                try:
                    batch = next(batches)
                except StopIteration:
                    break
                except Exception:
                    if stops.signal_name:  # a Ctrl-C reached the workers first
                        stop_reason = f"signal:{stops.signal_name}"
                        break
                    raise
                lr = learning_rate(cfg, step)
                stats = optimizer_step(forward, optimizer, lr, cfg.grad_clip,
                                       prepare_batch(batch, context.device, lam_config.image_size),
                                       clip_params)
                step += 1
                window_steps += 1
                for name, value in stats.items():
                    window[name] = window.get(name, 0.0) + value.float()

                if step % cfg.log_every == 0 or step == cfg.steps:
                    seconds = time.perf_counter() - window_start
                    means = {k: float(v) / window_steps for k, v in window.items()}
                    # Alone, sum_across_ranks copies and v / 1 is exact: means are unchanged.
                    means = {k: v / context.world_size
                             for k, v in sum_across_ranks(means, context).items()}
                    if not math.isfinite(means["loss"]):
                        raise FloatingPointError(
                            f"training loss became {means['loss']} by step {step} (lr={lr:g}); "
                            f"window stats {means}; lower --lr or check the data")
                    log({"split": "train", "step": step, "epoch": epoch, "lr": lr,
                         "elapsed_s": seconds_before + time.perf_counter() - started,
                         "samples_per_s": window_steps * cfg.batch_size / max(seconds, 1e-9),
                         **means})
                    if progress is not None:
                        progress.set_postfix(loss=f"{means['loss']:.4g}")
                    window, window_steps, window_start = {}, 0, time.perf_counter()
                if progress is not None:
                    progress.update(1)
                if cfg.val_every and step % cfg.val_every == 0 and step < cfg.steps:
                    run_validation()
                if cfg.save_every and step % cfg.save_every == 0 and step < cfg.steps:
                    save()
                out_of_time = cfg.max_minutes > 0 and time.perf_counter() - started > cfg.max_minutes * 60
                signalled, out_of_time = any_rank_true([bool(stops.signal_name), out_of_time], context)
                if signalled:
                    stop_reason = f"signal:{stops.signal_name or 'on another rank'}"
                elif out_of_time:
                    stop_reason = "time_budget"
                if stop_reason != "completed":
                    break
        if progress is not None:
            progress.close()
        if not stop_reason.startswith("signal"):
            final_validation = run_validation()
        save()
        return TrainResult(step=step, stop_reason=stop_reason, out=out,
                           final_validation=final_validation, history=history)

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
            raise ckpt.CheckpointError(f"corrupt checkpoint: optimizer state in {out} does not "
                                       f"fit this model ({error})") from error
        _match_parameter_layouts(optimizer)
        rng = ckpt.rng_state_of_rank(state, tensors, context.rank)
        if rng is not None and state.get("world_size") == context.world_size:
            ckpt.restore_rng_state(*rng)
        else:  # a different process count cannot replay the old streams; stay seeded
            _seed_everything(self.config.seed + 1_000 * context.rank + int(state["step"]))
        return int(state["step"]), list(state.get("history", []))

    @staticmethod
    def _rewrite_metrics(out: Path, history: list[dict]) -> None:
        # A resumed run drops records logged after its checkpoint, so the file matches history.
        with open(out / METRICS_FILE, "w") as handle:
            for record in history:
                handle.write(json.dumps(record) + "\n")


def _title(lam_config) -> str:
    return (f"{lam_config.paradigm} + {lam_config.regularizer} "
            f"(lambda={lam_config.effective_reg_weight:g}), d_z={lam_config.latent_dim}")


def train(train_config: TrainConfig, lam_config, components: Components | None = None) -> TrainResult:
    """Train a LAM as ``latent-gym train-lam`` does; see :class:`TrainConfig`."""
    return Trainer(train_config, lam_config, components).fit()
