"""One training stage of a policy: L_latent on video samples and/or L_act on demo samples, on the
shared loop (:mod:`latent_gym.training.loop`): AdamW with separate backbone / head learning rates on
a cosine schedule with a floor, resumable.

The output folder is the policy's checkpoint directory (``config.json`` + ``model.safetensors``,
loadable with :func:`~latent_gym.policies.load_policy`) plus the trainer state of
:mod:`latent_gym.training.trainer_state`, ``metrics.jsonl`` and ``training_curve.png``. Rerunning
a stage resumes from its last checkpoint; a finished stage is returned as it is. Under
``torchrun`` every rank trains on its own random batches (DDP averages the gradients) and rank 0
writes the checkpoints.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file
from torch import nn

from latent_gym.frames import frames_to_tensor
from latent_gym.policies.config import ACTING_FIELDS, STAGE_RUN_FIELDS, StageConfig
from latent_gym.policies.data import Samples, batch_images
from latent_gym.policies.modeling import Policy
from latent_gym.stops import StopRequests
from latent_gym.training.loop import Metrics, Schedule, TrainingLoop, checkpoint_run, optimizer_step, resume_run, seed_rank
from latent_gym.training.trainer_state import has_checkpoint, read_checkpoint

LOSSES = ("latent", "act", "frame")
"""L_latent (video samples), L_act (demo samples), L_frame (next frames of video samples: the control)."""


@dataclass
class StageResult:
    """What a finished stage reports (a stop signal raises :class:`~latent_gym.stops.Stopped` instead,
    once the stage's checkpoint is saved)."""

    out: Path
    steps: int
    """Steps done."""
    seconds: float
    """Training seconds over all runs of the stage."""
    samples_per_s: float
    """Training samples per second (all losses' samples) over the stage."""
    final: dict[str, float]
    """Mean of the last logged window's statistics."""
    history: list[dict]


class _Objective(nn.Module):
    """The stage's loss as a module (so DistributedDataParallel can wrap it)."""

    def __init__(self, policy: Policy, losses: tuple[str, ...], stage: StageConfig):
        super().__init__()
        self.policy, self.losses = policy, losses
        self.latent_weight, self.per_dimension = stage.latent_weight, stage.latent_loss_per_dimension

    def forward(self, batch: dict[str, Any]):
        policy = self.policy
        images = torch.cat([batch[f"{name}_images"] for name in self.losses])
        states = [batch[f"{name}_states"] for name in self.losses if f"{name}_states" in batch]
        states = torch.cat(states) if states else None  # with proprio every sampler adds them
        out = policy(images, _pad_tokens([batch[f"{name}_tokens"] for name in self.losses]), states)
        total, stats, start = 0.0, {}, 0
        for name in self.losses:
            count = len(batch[f"{name}_images"])
            part = {key: value[start : start + count] for key, value in out.items()}
            start += count
            if name == "latent":
                loss, terms = policy.latent_loss(part, batch["latents"], batch.get("codes"), self.per_dimension)
                loss = self.latent_weight * loss
            elif name == "frame":
                loss, terms = policy.frame_loss(part, batch["next_frames"])
            else:
                loss, terms = policy.action_loss(part, batch["actions"], batch["mask"])
            total = total + loss
            stats.update(terms)
        return total, stats


def _pad_tokens(rows: list[torch.Tensor]) -> torch.Tensor:
    length = max(row.shape[1] for row in rows)
    return torch.cat([torch.nn.functional.pad(row, (0, length - row.shape[1])) for row in rows])


def _sampler(samples: Samples, policy: Policy, batch_size: int, shift: int, device, name: str):
    """A function drawing one random batch of ``samples`` for the loss ``name``."""
    table = policy.tokenize(samples.instructions)

    def draw() -> dict[str, torch.Tensor]:
        index = torch.randint(0, len(samples), (batch_size,))
        batch = {
            f"{name}_images": batch_images(samples, index, shift, device),
            f"{name}_tokens": table[samples.instruction_ids[index]],
        }
        if samples.states is not None:
            batch[f"{name}_states"] = samples.states[index].to(device)
        if name == "latent":
            batch["latents"] = policy.to_target_latents(samples.latents[index].to(device))
            if samples.codes is not None:
                batch["codes"] = samples.codes[index].to(device)
        elif name == "frame":
            batch["next_frames"] = frames_to_tensor(samples.next_frames[index], device)
        else:
            batch["actions"] = samples.actions[index].to(device)
            batch["mask"] = samples.mask[index].to(device)
        return batch

    return draw


def _parameter_groups(policy: Policy, stage: StageConfig) -> list[dict]:
    backbone = list(policy.backbone.parameters())
    known = {id(p) for p in backbone}
    heads = [p for p in policy.parameters() if id(p) not in known]
    return [
        {"params": backbone, "lr": stage.backbone_lr, "weight_decay": stage.weight_decay, "name": "backbone"},
        {"params": heads, "lr": stage.head_lr, "weight_decay": stage.weight_decay, "name": "heads"},
    ]


def _schedule(stage: StageConfig) -> Schedule:
    return Schedule((stage.backbone_lr, stage.head_lr), stage.steps, stage.warmup_steps, stage.min_lr_ratio)


def _identity(policy: Policy, stage: StageConfig, losses: tuple[str, ...]) -> dict:
    """What a resumed run must agree on (steps and logging may change)."""
    stage_fields = {k: v for k, v in stage.to_dict().items() if k not in ("steps", "log_every", "save_every", *STAGE_RUN_FIELDS)}
    architecture = {k: v for k, v in policy.config.to_dict().items() if k not in ACTING_FIELDS}
    identity = {"policy_config": architecture, "stage": stage_fields, "losses": list(losses)}
    return json.loads(json.dumps(identity))  # as the checkpoint stores it (tuples become lists)


def train_stage(
    policy: Policy,
    stage: StageConfig,
    out: str | Path,
    losses: tuple[str, ...],
    videos: Samples | None = None,
    demos: Samples | None = None,
    extra: dict[str, Any] | None = None,
    title: str = "",
) -> StageResult:
    """Train ``policy`` in place on ``losses`` (``"latent"`` on ``videos``, ``"act"`` on ``demos``)
    into ``out``; resumes a checkpoint there, returns a finished one unchanged (loaded into ``policy``)."""
    from latent_gym.training.distributed import barrier, setup_distributed, teardown_distributed

    unknown = [name for name in losses if name not in LOSSES]
    if unknown or not losses:
        raise ValueError(f"losses must be a non-empty subset of {LOSSES}, got {losses!r}")
    if "latent" in losses and videos is None:
        raise ValueError("L_latent needs video samples (an annotated action-free set)")
    if "frame" in losses and (videos is None or videos.next_frames is None):
        raise ValueError("L_frame needs frame samples of an action-free recording (load_frame_samples)")
    if "act" in losses and demos is None:
        raise ValueError("L_act needs demo samples (an action-labelled set)")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} is a file; name a folder")
    if stage.num_threads:
        torch.set_num_threads(stage.num_threads)
    context = setup_distributed(stage.device)
    try:
        result = _train(policy, stage, out, losses, videos, demos, dict(extra or {}), title, context)
        barrier(context)  # no rank tears the group down while another is still in a collective
        return result
    finally:
        teardown_distributed(context)


def _train(policy, stage, out, losses, videos, demos, extra, title, context) -> StageResult:
    device = context.device
    identity = _identity(policy, stage, losses)
    seed_rank(stage.seed, context.rank)
    policy.to(device).train()
    optimizer = torch.optim.AdamW(_parameter_groups(policy, stage))
    step, history, seconds_before, completed = 0, [], 0.0, False
    if has_checkpoint(out):
        state, tensors = read_checkpoint(out)
        saved = state.get("identity") or {}
        if isinstance(saved.get("policy_config"), dict):  # older checkpoints also stored the acting fields
            saved = {**saved, "policy_config": {k: v for k, v in saved["policy_config"].items() if k not in ACTING_FIELDS}}
        if saved != identity:
            raise ValueError(
                f"--out {out} holds a training run with other settings; choose a new folder or remove it "
                f"(saved: {json.dumps(state.get('identity'), sort_keys=True)[:300]})"
            )
        policy.load_state_dict(load_file(str(out / "model.safetensors")))
        resume_run(out, state, tensors, optimizer, context, stage.seed)
        step, history, seconds_before = int(state["step"]), list(state["history"]), float(state["seconds"])
        completed = bool(state.get("completed"))  # older checkpoints lack it: their final save is redone
    draws = []
    for name in ("latent", "frame"):
        if name in losses:
            draws.append(_sampler(videos, policy, stage.batch_size, stage.random_shift, device, name))
    if "act" in losses:
        draws.append(_sampler(demos, policy, stage.batch_size, stage.random_shift, device, "act"))
    samples_per_step = stage.batch_size * len(draws)
    if completed and step >= stage.steps:  # a finished stage is returned as it is, nothing rewritten
        policy.eval()
        return _result(out, step, seconds_before, samples_per_step, history)
    objective = _Objective(policy, losses, stage)
    forward: nn.Module = objective
    if context.is_distributed:
        forward = nn.parallel.DistributedDataParallel(objective, device_ids=[device.index] if device.type == "cuda" else None)

    def batches():
        while True:
            batch = {}
            for draw in draws:
                batch.update(draw())
            yield batch

    def save(training: dict | None = None) -> None:
        state = {"step": loop.step, "identity": identity, "history": loop.history, "seconds": loop.elapsed_s(),
                 "steps": stage.steps, **({"completed": True} if training else {})}  # fmt: skip
        saved_extra = {**extra, "training": training} if training else extra
        checkpoint_run(out, lambda folder: policy.save(folder, saved_extra), optimizer, context, state, title)

    loop = TrainingLoop(
        forward, optimizer, _schedule(stage), steps=stage.steps, step=step, grad_clip=stage.grad_clip, context=context,
        metrics=Metrics.of_run(out, history, context, stage.log, name=title or None, config=identity), log_every=stage.log_every,
        samples_per_step=samples_per_step, progress=(title or "train-policy") if stage.show_progress else None, save=save,
        save_every=stage.save_every, what=title or "policy training", seconds_before=seconds_before, step_fn=optimizer_step,
    )  # fmt: skip
    try:
        with StopRequests() as stops:
            loop.run(batches(), stops)
        result = _result(out, loop.step, loop.elapsed_s(), samples_per_step, loop.history)
        save({"steps": result.steps, "seconds": round(result.seconds, 2), "samples_per_s": round(result.samples_per_s, 1)})
    finally:
        loop.metrics.close()
    policy.eval()
    return result


def _result(out: Path, steps: int, seconds: float, samples_per_step: int, history: list[dict]) -> StageResult:
    rate = steps * samples_per_step / max(seconds, 1e-9)
    final = {k: v for k, v in history[-1].items() if k not in ("split", "step")} if history else {}
    return StageResult(out, steps, seconds=seconds, samples_per_s=rate, final=final, history=history)
