"""``train_policy``: a strategy's stages end to end, from an annotated action-free set (``videos``)
and an action-labelled set (``demos``) to a policy checkpoint.

``OUT/`` is the final policy (``load_policy(OUT)``); a strategy with pretraining trains it in
``OUT/pretrain/`` first unless ``pretrained`` names one to reuse (one Stage II model serves DAP
and LAP, one JAP model serves JAP-DAP and JAP-LAP). Both stages resume when rerun.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from latent_gym.policies.config import PolicyConfig, StageConfig
from latent_gym.policies.data import Samples, load_demo_samples, load_frame_samples, load_video_samples
from latent_gym.policies.modeling import Policy, load_policy
from latent_gym.policies.strategies import STRATEGIES, Strategy
from latent_gym.policies.training import StageResult, train_stage

PRETRAIN_DIR = "pretrain"
_SHARED_ARCHITECTURE = ("backbone", "width", "feature_dim", "text_dim", "image_size", "proprio_dim", "head_hidden", "latent_dim")


@dataclass
class TrainPolicyConfig:
    """One ``latent-gym train-policy`` run."""

    strategy: str
    """A name in :data:`~latent_gym.policies.strategies.STRATEGIES`: ``scratch``, ``dap``, ``lap``, ``jap``, ``jap-dap``,
    ``jap-lap`` (docs/policies.md)."""
    demos: str
    """Action-labelled recording (Stage III's few demos)."""
    out: str
    """Folder of the policy checkpoint (resumed when rerun)."""
    videos: str | None = None
    """Annotated action-free set (``latent-gym annotate --out``) for the strategies with latent
    actions; the action-free recording itself for ``video-dap`` (the control); scratch reads none."""
    lam: str | None = None
    """The LAM checkpoint that annotated ``videos`` (checked against the annotation)."""
    pretrained: str | None = None
    """The strategy's pretraining (a Stage II model for dap and lap, a JAP policy for jap-dap and jap-lap) to start
    from instead of training one in OUT/pretrain."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """Architecture; its head, sizes and instructions are filled in from the strategy and the data."""
    stage: StageConfig = field(default_factory=StageConfig)
    """The final stage (Stage III; JAP's one stage)."""
    pretrain: StageConfig = field(default_factory=StageConfig)
    """Pretraining (Stage II, or the JAP model of JAP-DAP/JAP-LAP)."""
    proprio: bool = False
    """Also read the state vector s_t (h_t = Backbone(o_t, l, s_t)); off, as in the paper (front view
    only). Every recording it reads needs states (``latent-gym collect --record-state``)."""

    def __post_init__(self) -> None:
        STRATEGIES.check(self.strategy)
        strategy = STRATEGIES[self.strategy]
        if strategy.uses_latents:
            needs_videos = "latent" in strategy.losses or self.pretrained is None
            if needs_videos and (self.videos is None or self.lam is None):
                raise ValueError(
                    f"strategy {self.strategy!r} learns from latent actions: pass --videos (an annotated action-free set) and --lam"
                )
        elif strategy.pretraining is None and self.pretrained is not None:
            raise ValueError(f"strategy {self.strategy!r} has no pretraining: drop --pretrained")
        elif strategy.pretraining is not None and self.pretrained is None and self.videos is None:
            raise ValueError(f"strategy {self.strategy!r} pretrains on action-free videos: pass --videos (a recording)")


@dataclass
class TrainPolicyResult:
    out: Path
    strategy: str
    pretraining: StageResult | None
    final: StageResult | None
    """None after ``train_policy(..., pretrain_only=True)``."""


def _check_videos(videos: str, lam_dir: str) -> dict[str, Any]:
    """The LAM fingerprint, after checking the annotation was made by this LAM on action-free data."""
    from latent_gym.data.action_labels import require_action_free
    from latent_gym.data.annotation import annotate_command, lam_fingerprint, read_annotation

    fingerprint = lam_fingerprint(lam_dir)
    annotation = read_annotation(videos, lam_dir)
    require_action_free(annotation["source"], "--videos (its source recording)")
    made_by = annotation["lam"]
    again = f"label its recording with this LAM, `{annotate_command(annotation['source'], lam_dir)}`, and pass that folder"
    if made_by.get("latent_dim") != fingerprint["latent_dim"]:
        raise ValueError(
            f"--lam {lam_dir} has latent_dim {fingerprint['latent_dim']} but --videos {videos} holds "
            f"{made_by.get('latent_dim')}-dim latents: {again}"
        )
    if (made_by.get("config_hash"), made_by.get("weights_sha256")) != (fingerprint["config_hash"], fingerprint["weights_sha256"]):
        raise ValueError(f"--videos {videos} was annotated by another LAM ({made_by.get('path')}): {again}")
    return fingerprint


def _check_pretrained(model: Policy, strategy: Strategy, path: str, latent_dim: int | None) -> None:
    wanted, _ = strategy.pretraining.layout()
    if model.config.head != wanted:
        kind = f"a {strategy.pretraining.title} model (head {wanted!r})"
        raise ValueError(f"--pretrained {path} has head {model.config.head!r}; strategy {strategy.name!r} starts from {kind}")
    if latent_dim is not None and model.config.latent_dim != latent_dim:
        raise ValueError(
            f"--pretrained {path} predicts {model.config.latent_dim}-dim latents but --lam has latent_dim {latent_dim}"
        )


def _architecture(
    config: TrainPolicyConfig, demos: Samples, videos: Samples | None, lam, pretrained: Policy | None
) -> PolicyConfig:
    texts = set(demos.instructions) | set(videos.instructions if videos is not None else ())
    base = dataclasses.replace(
        config.policy,
        action_dim=int(demos.actions.shape[-1]),
        latent_dim=int(lam.latent_dim) if lam is not None else 0,
        codebook_size=int(getattr(lam.regularizer, "codebook_size", 0))
        if lam is not None and videos is not None and videos.codes is not None
        else 0,
        instructions=tuple(sorted(texts)),
        proprio_dim=int(demos.states.shape[1]) if demos.states is not None else 0,
    )
    if pretrained is None:
        return base
    # The inherited modules fix the shared architecture (and the vocabulary: its embedding table).
    shared = {name: getattr(pretrained.config, name) for name in _SHARED_ARCHITECTURE}
    missing = sorted(texts - set(pretrained.config.instructions))
    if missing:
        raise ValueError(f"--pretrained was trained without the instruction(s) {missing}: pretrain on data of these tasks")
    return dataclasses.replace(
        base, **shared, codebook_size=pretrained.config.codebook_size, instructions=pretrained.config.instructions
    )


def train_policy(config: TrainPolicyConfig, pretrain_only: bool = False) -> TrainPolicyResult:
    """Train ``config.strategy``'s stages; returns their results (the policy is at ``config.out``).

    ``pretrain_only`` trains the pretraining alone (into ``OUT/pretrain``) and stops there, so one
    pretrained model can be shared: ``latent_gym.study`` gives it to DAP and LAP as ``pretrained``.
    """
    from latent_gym.data.action_labels import require_labelled

    strategy = STRATEGIES[config.strategy]
    if pretrain_only and (strategy.pretraining is None or config.pretrained is not None):
        raise ValueError(f"pretrain_only needs a strategy with pretraining and no --pretrained, got {config.strategy!r}")
    out = Path(config.out)
    require_labelled(config.demos, "--demos")
    lam = fingerprint = None
    if config.videos is not None and strategy.uses_latents:
        fingerprint = _check_videos(config.videos, config.lam)
        from latent_gym.lam import load

        lam = load(config.lam)
    pretrained = load_policy(config.pretrained) if config.pretrained is not None else None
    if pretrained is not None:
        _check_pretrained(pretrained, strategy, config.pretrained, None if lam is None else lam.latent_dim)
    image_size = pretrained.config.image_size if pretrained is not None else config.policy.image_size
    chunk = config.policy.chunk_size
    proprio = config.proprio or (pretrained is not None and pretrained.config.proprio_dim > 0)
    demos = load_demo_samples(config.demos, image_size, chunk, proprio)
    needs_videos = "latent" in strategy.losses or (strategy.pretraining is not None and pretrained is None)
    videos = None
    if needs_videos and strategy.videos == "recording":
        videos = load_frame_samples(config.videos, image_size, config.policy.frame_size, proprio)
    elif needs_videos:
        videos = load_video_samples(config.videos, image_size, lam, proprio)
    architecture = _architecture(config, demos, videos, lam, pretrained)
    provenance = {
        "strategy": strategy.name,
        "lam": fingerprint,
        "videos": str(Path(config.videos).resolve()) if config.videos else None,
        "demos": str(Path(config.demos).resolve()),
        "task_ids": sorted(set(demos.task_ids) | set(videos.task_ids if videos is not None else ())),
        "data_image_size": demos.data_image_size,
    }

    def set_statistics(model: Policy) -> None:
        if demos.states is not None:
            model.set_state_statistics(demos.states.numpy())

    pretraining = None
    if strategy.pretraining is not None and pretrained is None:
        head, losses = strategy.pretraining.layout()
        torch.manual_seed(config.pretrain.seed)  # the initial weights follow the stage's seed
        pretrained = Policy(dataclasses.replace(architecture, head=head))
        if videos.latents is not None:
            pretrained.set_latent_statistics(videos.latents.numpy())
        set_statistics(pretrained)
        if "act" in losses:
            pretrained.set_action_statistics(demos.actions[:, 0].numpy())
        pretrain_extra = {**provenance, "strategy": f"{strategy.name} pretraining ({head})", "stage": config.pretrain.to_dict()}
        pretraining = train_stage(
            pretrained,
            config.pretrain,
            out / PRETRAIN_DIR,
            losses,
            videos,
            demos,
            pretrain_extra,
            f"{strategy.name}: pretraining",
        )
        provenance["pretrained"] = str((out / PRETRAIN_DIR).resolve())
        if pretrain_only:
            return TrainPolicyResult(out, strategy.name, pretraining, None)
    elif pretrained is not None:
        provenance["pretrained"] = str(Path(config.pretrained).resolve())

    torch.manual_seed(config.stage.seed)
    policy = Policy(dataclasses.replace(architecture, head=strategy.head))
    policy.set_action_statistics(demos.actions[:, 0].numpy())
    set_statistics(policy)
    if videos is not None and videos.latents is not None:
        policy.set_latent_statistics(videos.latents.numpy())
    if pretrained is not None:
        # One target space for inherited latent heads: the pretrained model's statistics.
        for name in ("latent_mean", "latent_std", "latent_low", "latent_high", "state_mean", "state_std"):
            getattr(policy, name).copy_(getattr(pretrained, name))
        for name in strategy.inherit:
            getattr(policy, name).load_state_dict(getattr(pretrained, name).state_dict())
    provenance["stage"] = config.stage.to_dict()
    final = train_stage(policy, config.stage, out, strategy.losses, videos, demos, provenance, f"{strategy.name}")
    return TrainPolicyResult(out, strategy.name, pretraining, final)
