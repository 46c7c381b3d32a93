"""Typed configuration of a LAM training run (everything except the model, see LAMConfig)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from latent_gym.config_checks import check_choice, check_int, check_number, is_int, is_number
from latent_gym.tracking import TRACKERS

LR_SCHEDULES = ("constant", "cosine")

# Fields that may change when a run is resumed: they steer how long and how visibly the run
# goes on, not what it computes, so changing them keeps the resumed run equal to a long one.
RESUMABLE_OVERRIDES = frozenset(
    {
        "steps",
        "out",
        "resume",
        "val_every",
        "save_every",
        "log_every",
        "num_workers",
        "num_threads",
        "device",
        "max_minutes",
        "progress",
    }
)


TRAIN_OWNED = ("data", "out", "resume", "progress", "device", "num_threads", "extra", "log")
"""TrainConfig fields a pipeline sets itself (paths, resumption, where and how visibly it runs),
so a study spec or a stage config never carries them."""


@dataclass
class TrainConfig:
    """How to train a latent action model on a frame-pair dataset.

    The paper's Stage I uses AdamW, a constant learning rate of 2.5e-5, weight decay 1e-2 and a
    global batch of 256 for 150k steps on a 700M transformer; the defaults here suit the small
    convolutional backbone on a CPU (see docs/training.md, "Training a latent action model").
    """

    data: str = ""
    """Path of the Minari frame-pair dataset (a folder written by `latent-gym collect`)."""
    out: str = ""
    """Output folder: checkpoint (model.safetensors, config.json, trainer_state.*),
    metrics.jsonl and training_curve.png."""
    steps: int = 1000
    """Number of optimizer steps to train for (a resumed run continues up to this count)."""
    batch_size: int = 64
    """Global batch size, split evenly across DDP processes."""
    lr: float = 3e-4
    """AdamW learning rate (peak value when warmup or cosine decay is used)."""
    weight_decay: float = 1e-2
    """AdamW decoupled weight decay (the paper's Stage I value)."""
    betas: tuple[float, float] = (0.9, 0.999)
    """AdamW moment coefficients."""
    grad_clip: float = 1.0
    """Clip the global gradient norm to this value; 0 disables clipping."""
    warmup_steps: int = 0
    """Linear learning-rate warmup from 0 over this many steps."""
    lr_schedule: str = "constant"
    """'constant' (the paper's Stage I) or 'cosine' decay to min_lr_ratio * lr at the last step."""
    min_lr_ratio: float = 0.1
    """Final learning rate of the cosine schedule as a fraction of lr."""
    offsets: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Frame offsets k the training pairs (o_t, o_t+k) are drawn from (the paper: 1..5)."""
    val_offsets: tuple[int, ...] = (1,)
    """Frame offsets of the validation pairs; SSIM/MSE gain are defined on (o_t, o_t+1)."""
    val_fraction: float = 0.1
    """Fraction of episodes held out for validation (split by episode, seeded)."""
    val_every: int = 500
    """Validate every this many steps (and always at the end); 0 validates only at the end."""
    val_samples: int = 512
    """Number of held-out frame pairs scored per validation (a fixed, seeded subset)."""
    save_every: int = 1000
    """Write a checkpoint every this many steps (and always at the end); 0 only at the end."""
    log_every: int = 10
    """Append averaged training losses to metrics.jsonl every this many steps."""
    seed: int = 0
    """Seed of model initialization, data order, train/val split and model noise."""
    num_workers: int = 0
    """DataLoader worker processes per training process."""
    num_threads: int = 0
    """torch intra-op threads of each training process; 0 keeps torch's default. On a busy
    shared CPU, 1 is often fastest (threads otherwise wait on each other)."""
    device: str = "auto"
    """'auto' (CUDA when available, else CPU), 'cpu', 'cuda' or 'cuda:N'. Under torchrun on
    GPUs each process uses cuda:LOCAL_RANK."""
    max_minutes: float = 0.0
    """Stop (with a checkpoint) after this many minutes of training; 0 means no time limit."""
    resume: bool = False
    """Continue from the checkpoint in `out` instead of starting over."""
    find_unused_parameters: bool = False
    """Pass find_unused_parameters=True to DDP, for models with parameters a loss may skip."""
    progress: bool = True
    """Show a tqdm progress bar (rank 0 only)."""
    log: str = "none"
    """Also log the metrics to ``tensorboard`` (OUT/tensorboard) or an offline ``wandb`` run (OUT/wandb); ``none``: metrics.jsonl only."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the checkpoint (for example the command line)."""

    def __post_init__(self) -> None:
        self.betas = tuple(float(b) for b in self.betas)
        self.offsets = tuple(int(k) for k in self.offsets)
        self.val_offsets = tuple(int(k) for k in self.val_offsets)
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad field and its value."""
        positive_ints = {
            "steps": self.steps,
            "batch_size": self.batch_size,
            "log_every": self.log_every,
            "val_samples": self.val_samples,
        }
        for name, value in positive_ints.items():
            check_int(f"TrainConfig.{name}", value, minimum=1)
        non_negative_ints = {
            "val_every": self.val_every,
            "save_every": self.save_every,
            "warmup_steps": self.warmup_steps,
            "num_workers": self.num_workers,
            "num_threads": self.num_threads,
            "seed": self.seed,
        }
        for name, value in non_negative_ints.items():
            check_int(f"TrainConfig.{name}", value, minimum=0)
        if not (is_number(self.lr, 0.0) and self.lr > 0):
            raise ValueError(f"TrainConfig.lr must be a finite number > 0, got {self.lr!r}")
        for name in ("weight_decay", "grad_clip", "max_minutes"):
            check_number(f"TrainConfig.{name}", getattr(self, name), minimum=0.0)
        if len(self.betas) != 2 or not all(0.0 <= b < 1.0 for b in self.betas):
            raise ValueError(f"TrainConfig.betas must be two numbers in [0, 1), got {self.betas!r}")
        check_choice("log", self.log, TRACKERS)
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"TrainConfig.lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        if not 0.0 <= self.min_lr_ratio <= 1.0:
            raise ValueError(f"TrainConfig.min_lr_ratio must be in [0, 1], got {self.min_lr_ratio!r}")
        for name in ("offsets", "val_offsets"):
            offsets = getattr(self, name)
            if not offsets or not all(is_int(k, 1) for k in offsets) or len(set(offsets)) != len(offsets):
                raise ValueError(f"TrainConfig.{name} must be distinct integers >= 1, got {offsets!r}")
        if not 0.0 < self.val_fraction < 1.0:
            raise ValueError(f"TrainConfig.val_fraction must be in (0, 1), got {self.val_fraction!r}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ValueError(f"TrainConfig.device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {self.device!r}")
        if not self.out:
            raise ValueError("TrainConfig.out (the output folder) must be set, got ''")

    def to_dict(self) -> dict:
        values = dataclasses.asdict(self)
        for name in ("betas", "offsets", "val_offsets"):
            values[name] = list(values[name])
        return values

    @classmethod
    def from_dict(cls, values: dict) -> TrainConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown} (known: {sorted(known)})")
        return cls(**values)

    @property
    def out_path(self) -> Path:
        return Path(self.out)


def changed_fields(saved: TrainConfig, current: TrainConfig) -> dict[str, tuple]:
    """Fields, outside RESUMABLE_OVERRIDES, whose values differ: {name: (saved, current)}."""
    before, after = saved.to_dict(), current.to_dict()
    return {
        name: (before[name], after[name])
        for name in before
        if name not in RESUMABLE_OVERRIDES | {"extra"} and before[name] != after[name]
    }
