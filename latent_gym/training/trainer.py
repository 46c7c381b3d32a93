"""LAM training: frame-pair batches, the LAM's loss and its validation on the shared loop
(:mod:`latent_gym.training.loop`: AdamW steps, checkpoints, resume, DDP, stop signals)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

from latent_gym.stops import StopRequests
from latent_gym.training import trainer_state as ckpt
from latent_gym.training.config import TrainConfig, changed_fields
from latent_gym.training.data_loading import (
    ResumableDistributedSampler,
    batches_per_epoch,
    loader_seed,
    make_train_loader,
    prepare_batch,
)
from latent_gym.training.distributed import DistContext, barrier, setup_distributed, teardown_distributed
from latent_gym.training.loop import (
    Metrics,
    Schedule,
    TrainingLoop,
    checkpoint_run,
    optimizer_step,
    resume_run,
    seed_everything,
    seed_rank,
)
from latent_gym.training.objective import LossFunction, TrainingObjective
from latent_gym.training.validation import validate, validation_subset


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


def _schedule(config: TrainConfig) -> Schedule:
    return Schedule((config.lr,), config.steps, config.warmup_steps, config.min_lr_ratio, cosine=config.lr_schedule == "cosine")


def learning_rate(config: TrainConfig, step: int) -> float:
    """Warmup then constant or cosine decay; a pure function of the step, so resume is exact."""
    return _schedule(config)(step)[0]


@dataclass
class _Run:
    """The state of one training run, shared by the Trainer's methods."""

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
    """The step the run starts from (then the loop's)."""
    history: list
    seconds_before: float
    """Training seconds of the run before it was resumed."""
    sampler: ResumableDistributedSampler | None = None
    loader: object = None
    epoch_batches: int = 0
    val_subset: object = None
    loop: TrainingLoop | None = None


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
                result = self._fit(context, stops)
            barrier(context)  # no rank tears the group down while another is still in a collective
            return result
        finally:
            teardown_distributed(context)
            torch.set_num_threads(threads_before)

    def _fit(self, context: DistContext, stops: StopRequests) -> TrainResult:
        cfg = self.config
        run = self._start_run(context)
        finished = next((r for r in reversed(run.history) if r["split"] == "val" and r["step"] == cfg.steps), None)
        if run.step >= cfg.steps and finished is not None:
            # A finished run resumed: nothing to train, and nothing rewritten (other processes may read it).
            final_validation = {k: v for k, v in finished.items() if k not in ("split", "step")}
            return TrainResult(step=run.step, stop_reason="completed", out=cfg.out_path,
                               final_validation=final_validation, history=run.history)  # fmt: skip
        run.loop = loop = TrainingLoop(
            run.forward, run.optimizer, _schedule(cfg), steps=cfg.steps, step=run.step, grad_clip=cfg.grad_clip,
            context=context, metrics=Metrics.of_run(cfg.out_path, run.history, context, cfg.log, config=cfg.to_dict()),
            log_every=cfg.log_every, samples_per_step=cfg.batch_size, record=lambda step: {"epoch": (step - 1) // run.epoch_batches},
            progress="train-lam" if cfg.progress else None, save=lambda: self._save(run), save_every=cfg.save_every,
            what="LAM training", max_minutes=cfg.max_minutes, seconds_before=run.seconds_before, step_fn=optimizer_step,
        )  # fmt: skip
        run.model.train()
        try:
            stop_reason = loop.run(self._batches(run, stops), stops, after_step=lambda step: self._validate_if_due(run, step))
            final_validation = self._validate(run)
            self._save(run)
        finally:
            loop.metrics.close()
        return TrainResult(
            step=loop.step, stop_reason=stop_reason, out=cfg.out_path, final_validation=final_validation, history=loop.history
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
        )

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

    # -- batches, validation, checkpoints ------------------------------------------------------
    def _batches(self, run: _Run, stops: StopRequests):
        """This rank's batches from the loop's step on, epoch after epoch (resumes mid-epoch
        exactly); yields None when the loader fails because of a stop signal."""
        cfg, context = self.config, run.context
        while True:
            epoch = run.loop.step // run.epoch_batches
            run.sampler.set_epoch(epoch)
            run.sampler.set_start_index(run.loop.step % run.epoch_batches * run.per_rank_batch)
            run.loader.generator.manual_seed(loader_seed(cfg.seed, epoch, context.rank))
            batches = iter(run.loader)
            while True:
                try:
                    batch = next(batches)
                except StopIteration:
                    break
                except Exception:
                    if stops.signal_name:
                        yield None
                        return
                    raise
                yield prepare_batch(batch, context.device, run.lam_config.image_size)

    def _validate_if_due(self, run: _Run, step: int) -> None:
        cfg = self.config
        if cfg.val_every and step % cfg.val_every == 0 and step < cfg.steps:
            self._validate(run)

    def _validate(self, run: _Run) -> dict:
        rng = ckpt.capture_rng_state()  # validation must not shift the training RNG stream
        results = validate(run.objective, run.val_subset, run.per_rank_batch, run.context, run.lam_config.image_size)
        ckpt.restore_rng_state(*rng)
        run.loop.metrics.log({"split": "val", "step": run.loop.step, **results})
        return results

    def _save(self, run: _Run) -> None:
        loop = run.loop
        last_val = next((r for r in reversed(loop.history) if r["split"] == "val"), None)
        extra = {"training": {"step": loop.step, "validation": last_val}}
        state = {"step": loop.step, "train_seconds": loop.elapsed_s(), "train_config": self.config.to_dict(),
                 "lam_config": run.lam_config.to_dict(), "history": loop.history}  # fmt: skip

        def save_model(folder: Path) -> None:
            self.components.save_model(run.model, folder, extra)

        checkpoint_run(self.config.out_path, save_model, run.optimizer, run.context, state, _title(run.lam_config))

    def _restore(self, resume: dict, model: nn.Module, optimizer, context: DistContext):
        state, tensors = resume["state"], resume["tensors"]
        out = self.config.out_path
        try:
            loaded = self.components.load_model(out)
            model.load_state_dict(loaded.state_dict())
        except Exception as error:
            raise ckpt.CheckpointError(f"cannot restore the model from {out}: {error}") from error
        resume_run(out, state, tensors, optimizer, context, self.config.seed)
        return int(state["step"]), list(state.get("history", []))


def _title(lam_config) -> str:
    return (
        f"{lam_config.paradigm} + {lam_config.regularizer} "
        f"(lambda={lam_config.effective_reg_weight:g}), d_z={lam_config.latent_dim}"
    )


def train(train_config: TrainConfig, lam_config, components: Components | None = None) -> TrainResult:
    """Train a LAM as ``latent-gym train-lam`` does; see :class:`TrainConfig`."""
    return Trainer(train_config, lam_config, components).fit()
