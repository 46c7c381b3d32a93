"""Held-out validation: the training losses plus the paper's SSIM gain and MSE gain."""

from __future__ import annotations

import math

import torch
from torch.utils.data import DataLoader, Dataset, Subset

from latent_gym.frames import frames_to_tensor
from latent_gym.training.data_loading import prepare_batch
from latent_gym.training.distributed import DistContext, sum_across_ranks
from latent_gym.training.objective import TrainingObjective


def validation_subset(dataset: Dataset, num_samples: int, seed: int, context: DistContext) -> Subset:
    """This rank's share of a fixed, seeded subset of the validation pairs."""
    generator = torch.Generator().manual_seed(seed)
    chosen = torch.randperm(len(dataset), generator=generator)[:num_samples].tolist()
    return Subset(dataset, sorted(chosen)[context.rank :: context.world_size])


@torch.no_grad()
def validate(
    objective: TrainingObjective, subset: Subset, batch_size: int, context: DistContext, image_size: int
) -> dict[str, float]:
    """Mean validation losses and gains over the subset, combined across ranks.

    Gains follow the paper: SSIM gain = [SSIM(o', o^') - SSIM(o, o')] / [1 - SSIM(o, o')] and
    MSE gain = [MSE(o, o') - MSE(o', o^')] / MSE(o, o'). Pairs with o == o' have no gain
    (both denominators vanish): they are excluded and counted in ``gain_excluded``.
    """
    from latent_gym.metrics import mse_gain, ssim_gain

    model = objective.model
    was_training = model.training
    model.eval()
    sums: dict[str, float] = {"samples": 0.0, "gain_scored": 0.0, "ssim_gain_sum": 0.0, "mse_gain_sum": 0.0}
    can_predict = bool(getattr(model, "can_predict", False))
    try:
        for batch in DataLoader(subset, batch_size=batch_size, shuffle=False):
            batch = prepare_batch(batch, context.device, image_size)
            size = batch["obs"].shape[0]
            loss, stats = objective(batch)
            sums["samples"] += size
            for name, value in {"loss": loss, **stats}.items():
                sums[f"{name}_sum"] = sums.get(f"{name}_sum", 0.0) + float(value) * size
            if can_predict:
                obs, next_obs = frames_to_tensor(batch["obs"]), frames_to_tensor(batch["next_obs"])
                predicted = model.predict(obs, model.encode(obs, next_obs)).clamp(0.0, 1.0)
                for name, gain_fn in (("ssim_gain", ssim_gain), ("mse_gain", mse_gain)):
                    gains = gain_fn(obs, next_obs, predicted)
                    defined = ~torch.isnan(gains)
                    sums[f"{name}_sum"] += float(gains[defined].sum())
                sums["gain_scored"] += float(defined.sum())
    finally:
        model.train(was_training)
    # Every rank must contribute the same keys to the all-reduce, even with an empty shard.
    sums = sum_across_ranks(sums, context)
    samples, scored = sums.pop("samples"), sums.pop("gain_scored")
    results: dict[str, float] = {"samples": int(samples)}
    for key, total in sums.items():
        name = key[: -len("_sum")]
        if name in ("ssim_gain", "mse_gain"):
            if can_predict:  # paradigms without an FDM (cfd_ae) have no gains to report
                results[name] = total / scored if scored else math.nan
        else:
            results[name] = total / samples if samples else math.nan
    if can_predict:
        # Every scored batch adds all its pairs to samples: the rest are the excluded ones.
        results["gain_scored"], results["gain_excluded"] = int(scored), int(samples - scored)
    return results
