"""Typed configs of a policy: its architecture (:class:`PolicyConfig`, stored in the checkpoint)
and how one training stage runs (:class:`StageConfig`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from latent_gym.config_checks import check_choice, check_int, check_number, config_from_dict, is_int
from latent_gym.tracking import TRACKERS

HEAD_LAYOUTS = ("latent", "action", "latent-action", "joint", "frame")
"""What a policy predicts from h_t: ``latent`` ẑ (Stage II), ``action`` a chunk of actions (DAP,
scratch), ``latent-action`` ẑ then actions from ẑ (LAP), ``joint`` [ẑ, actions] from one head (JAP),
``frame`` the next frame at ``frame_size`` (the video-pretraining control, no latent actions)."""
BACKBONES = ("resnet", "vit")
EXECUTIONS = ("open-loop", "ensemble")
ACTING_FIELDS = ("execution", "action_steps", "ensemble_decay")
"""PolicyConfig fields that only steer acting (``Policy.set_execution``), not training."""
DERIVED_FIELDS = ("head", "action_dim", "latent_dim", "codebook_size", "instructions", "proprio_dim")
"""PolicyConfig fields ``train_policy`` fills in from the strategy, the LAM and the data (so not flags or spec keys)."""
STAGE_RUN_FIELDS = ("device", "num_threads", "show_progress", "log")
"""StageConfig fields that say where and how visibly a stage runs, not what it computes."""


@dataclass
class PolicyConfig:
    """Architecture of a policy h_t = Backbone(o_t, l), heads on h_t; saved in its config.json."""

    head: str = "action"
    """Head layout, one of ``HEAD_LAYOUTS`` (the strategy picks it)."""
    action_dim: int = 0
    """d_a: size of one physical action (0 for a Stage II model, which predicts no actions)."""
    latent_dim: int = 0
    """d_z of the LAM whose latent actions the policy predicts (0 when it predicts none)."""
    codebook_size: int = 0
    """Codes of a VQ LAM: the latent head then also predicts code logits (cross-entropy); 0 otherwise."""
    chunk_size: int = 8
    """Actions predicted per step (the paper: 8 for 7-DoF single-arm, 50 for 14-DoF dual-arm)."""
    image_size: int = 64
    """Square side the front-view frames are resized to (INTER_AREA) before the backbone."""
    backbone: str = "resnet"
    """``resnet`` (a FiLM-conditioned residual conv net that trains on a CPU) or ``vit`` (a small vision
    transformer, FiLM on its pooled features; for GPU runs)."""
    width: int = 16
    """Channels of the first residual stage (doubled per stage; 16 trains at ~800 samples/s on two
    CPU cores, wider suits a GPU) or the ViT's embedding size / 6."""
    feature_dim: int = 256
    """Size of h_t."""
    head_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of every head MLP."""
    instructions: tuple[str, ...] = ()
    """Instructions seen in training: their words are the learned embedding's vocabulary (other
    words share an unknown-word token); with exactly one, it is the default when acting."""
    frame_size: int = 8
    """Side of the next frame the ``frame`` head predicts (the video-pretraining control's target)."""
    text_dim: int = 64
    """Size of the instruction embedding that produces the FiLM scales and shifts."""
    proprio_dim: int = 0
    """Size of the proprioceptive state appended to h_t (0: front view only, as in the paper)."""
    clamp_in_training: bool = False
    """Clamp ẑ_t to the annotated latent range before the action head in training too (LAP,
    JAP-LAP). Off: the paper's LAP, unclamped in training; acting always clamps."""
    normalize_latents: bool = False
    """Standardize latent targets with the annotated latents' mean/std (the paper's Q5 ablation);
    False keeps the LAM's own scale (the paper's recommendation)."""
    execution: str = "open-loop"
    """How chunks run: ``open-loop`` (execute ``action_steps`` actions, then predict again) or
    ``ensemble`` (predict every step, average the overlapping chunks' actions, as in ACT)."""
    action_steps: int = 0
    """Actions executed per predicted chunk in ``open-loop`` (0: the whole chunk)."""
    ensemble_decay: float = 0.01
    """Temporal ensembling weight exp(-decay * i), i = 0 for the oldest prediction."""

    def __post_init__(self) -> None:
        self.head_hidden = tuple(self.head_hidden)
        self.instructions = tuple(self.instructions)
        check_choice("head", self.head, HEAD_LAYOUTS)
        check_choice("backbone", self.backbone, BACKBONES)
        check_choice("execution", self.execution, EXECUTIONS)
        for name in ("chunk_size", "image_size", "width", "feature_dim", "text_dim", "frame_size"):
            check_int(name, getattr(self, name), minimum=1)
        for name in ("action_dim", "latent_dim", "codebook_size", "proprio_dim", "action_steps"):
            check_int(name, getattr(self, name), minimum=0)
        check_number("ensemble_decay", self.ensemble_decay, minimum=0.0)
        if self.image_size < 16:
            raise ValueError(f"image_size must be >= 16, got {self.image_size!r}")
        if not all(is_int(size, 1) for size in self.head_hidden):
            raise ValueError(f"head_hidden must be positive ints, got {self.head_hidden!r}")
        if self.action_steps > self.chunk_size:
            raise ValueError(f"action_steps ({self.action_steps}) cannot exceed chunk_size ({self.chunk_size})")

    def check_sizes(self) -> None:
        """Raise unless the sizes the head needs are set (a template config may leave them 0)."""
        if self.predicts_latents and self.latent_dim < 1:
            raise ValueError(f"head {self.head!r} predicts latent actions: latent_dim must be >= 1, got {self.latent_dim!r}")
        if self.predicts_actions and self.action_dim < 1:
            raise ValueError(f"head {self.head!r} predicts actions: action_dim must be >= 1, got {self.action_dim!r}")

    @property
    def predicts_latents(self) -> bool:
        return self.head in ("latent", "latent-action", "joint")

    @property
    def predicts_actions(self) -> bool:
        return self.head not in ("latent", "frame")

    @property
    def executed_steps(self) -> int:
        """Actions run open-loop per chunk."""
        return self.action_steps or self.chunk_size

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyConfig:
        return config_from_dict(cls, data, "PolicyConfig")


@dataclass
class StageConfig:
    """How one training stage runs. The paper's Stages II/III use AdamW, a base learning rate of
    2.5e-5 with 1e-5 for the VLM and 1e-4 for the action head, a cosine schedule with a minimum
    learning rate, weight decay 1e-8 and batches of 128-256 for 80k-150k steps; these defaults
    scale that to a small backbone trained from scratch on a CPU."""

    steps: int = 3000
    """Optimizer steps."""
    batch_size: int = 64
    """Samples per step (JAP: each of its two data sources contributes ``batch_size`` samples)."""
    backbone_lr: float = 3e-4
    """Peak learning rate of the backbone (the paper's VLM learning rate, scaled)."""
    head_lr: float = 1e-3
    """Peak learning rate of the heads (the paper's action-head learning rate, scaled)."""
    min_lr_ratio: float = 0.1
    """Cosine schedule floor as a fraction of the peak learning rate."""
    warmup_steps: int = 100
    """Linear warm-up steps before the cosine decay."""
    weight_decay: float = 1e-8
    """AdamW weight decay (the paper's Stages II/III value)."""
    grad_clip: float = 1.0
    """Gradient norm clip (0: off)."""
    random_shift: int = 4
    """Random-shift augmentation in pixels at ``image_size`` (0: off, as in the paper; at small
    data sizes it matters, see docs/policies.md)."""
    latent_weight: float = 1.0
    """Weight of L_latent beside L_act where a stage optimizes both (JAP)."""
    latent_loss_per_dimension: bool = False
    """L_latent as the mean over d_z instead of the sum (its scale then does not grow with d_z
    beside L_act's; JAP's two terms are logged apart as ``latent_mse`` and ``act_mse``)."""
    seed: int = 0
    """Seed of the weights, the batch order and the augmentation."""
    log_every: int = 50
    """Steps between logged records (metrics.jsonl, progress bar)."""
    save_every: int = 500
    """Steps between resumable training checkpoints."""
    num_threads: int = 0
    """torch intra-op threads (0: torch's default)."""
    device: str = "cpu"
    """``cpu``, ``cuda`` or ``cuda:N``."""
    show_progress: bool = True
    """Show a tqdm progress bar."""
    log: str = "none"
    """Also log the metrics to ``tensorboard`` (OUT/tensorboard) or an offline ``wandb`` run (OUT/wandb)."""

    def __post_init__(self) -> None:
        check_choice("log", self.log, TRACKERS)
        for name in ("steps", "batch_size", "log_every", "save_every"):
            check_int(name, getattr(self, name), minimum=1)
        for name in ("warmup_steps", "random_shift", "seed", "num_threads"):
            check_int(name, getattr(self, name), minimum=0)
        for name in ("backbone_lr", "head_lr", "weight_decay", "grad_clip", "latent_weight"):
            check_number(name, getattr(self, name), minimum=0.0)
        check_number("min_lr_ratio", self.min_lr_ratio, minimum=0.0)
        if self.min_lr_ratio > 1:
            raise ValueError(f"min_lr_ratio must be in [0, 1], got {self.min_lr_ratio!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StageConfig:
        return config_from_dict(cls, data, "StageConfig")
