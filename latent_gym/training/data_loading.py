"""Batches for training: a resumable distributed sampler, DataLoaders and device transfer."""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from latent_gym.frames import resize_frames
from latent_gym.training.distributed import DistContext

IMAGE_KEYS = ("obs", "next_obs")


class ResumableDistributedSampler(DistributedSampler):
    """DistributedSampler whose epoch can start part-way through, for exact resumption.

    The permutation depends only on (seed, epoch), so skipping the first ``start_index``
    samples of an epoch puts a resumed run on the very samples an uninterrupted run would see.
    Also used with one process (num_replicas=1), so both cases share one code path.
    """

    def __init__(self, dataset: Dataset, context: DistContext, seed: int):
        super().__init__(dataset, num_replicas=context.world_size, rank=context.rank, shuffle=True, seed=seed, drop_last=False)
        self.start_index = 0

    def set_start_index(self, start_index: int) -> None:
        self.start_index = int(start_index)

    def __iter__(self) -> Iterator[int]:
        indices = list(super().__iter__())
        return iter(indices[self.start_index :])

    def __len__(self) -> int:
        return max(self.num_samples - self.start_index, 0)


def _seed_worker(worker_id: int) -> None:
    # torch seeds each worker from the loader's generator; numpy and random follow that seed
    # so any augmentation in the dataset is reproducible too.
    import random

    import numpy as np

    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


def make_train_loader(
    dataset: Dataset, sampler: ResumableDistributedSampler, per_rank_batch: int, num_workers: int, device: torch.device
) -> DataLoader:
    """DataLoader with full batches only (constant batch statistics for VCM/SIGReg)."""
    return DataLoader(
        dataset,
        batch_size=per_rank_batch,
        sampler=sampler,
        drop_last=True,
        num_workers=num_workers,
        pin_memory=device.type == "cuda",
        # Workers restart each epoch with seeds from a private generator that the trainer
        # reseeds per (epoch, rank): reproducible, resumable, and off the model's global RNG.
        persistent_workers=False,
        worker_init_fn=_seed_worker if num_workers else None,
        generator=torch.Generator(),
    )


def batches_per_epoch(sampler: ResumableDistributedSampler, per_rank_batch: int) -> int:
    return sampler.num_samples // per_rank_batch


def loader_seed(seed: int, epoch: int, rank: int) -> int:
    """Seed of the DataLoader generator for one epoch of one rank (fixed by position only)."""
    return (seed * 1_000_003 + epoch * 7919 + rank) % 2**63


def prepare_batch(batch: dict, device: torch.device, image_size: int) -> dict:
    """Move a collated batch to the device, its frames at the model's image size (resized the
    way frames are resized everywhere else, so training sees what scoring and env loops see)."""
    prepared = {}
    for key, value in batch.items():
        if torch.is_tensor(value):
            if key in IMAGE_KEYS and tuple(value.shape[1:3]) != (image_size, image_size):
                value = torch.from_numpy(resize_frames(value.numpy(), image_size, name=key))
            value = value.to(device, non_blocking=True)
        prepared[key] = value
    return prepared
