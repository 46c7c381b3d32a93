"""Process-group setup so the same training code runs alone or under `torchrun` (DDP)."""

from __future__ import annotations

import datetime
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass
class DistContext:
    """Where this process sits in the job: rank, world size and its device."""

    rank: int = 0
    """Global rank of this process (0 when not distributed)."""
    world_size: int = 1
    """Number of training processes."""
    device: torch.device = torch.device("cpu")
    """Device this process trains on."""
    initialized_here: bool = False
    """True when setup_distributed created the process group (so teardown destroys it)."""

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """Turn a TrainConfig.device string into a torch.device, checking CUDA is there."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(f"device {name!r} was asked for but torch sees no CUDA device")
        if name == "cuda":
            return torch.device("cuda", local_rank % torch.cuda.device_count())
        count = torch.cuda.device_count()
        if torch.device(name).index >= count:  # torch would fail later, at the first tensor moved there
            raise ValueError(f"device {name!r} was asked for but torch sees {count} CUDA device(s): cuda:0 to cuda:{count - 1}")
    return torch.device(name)


def setup_distributed(device_name: str) -> DistContext:
    """Join the torchrun process group when launched by torchrun, else run as a single process.

    gloo is used on CPU and nccl on GPU; torchrun's environment variables (RANK, WORLD_SIZE,
    LOCAL_RANK, MASTER_ADDR/PORT) are all that is needed.
    """
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = resolve_device(device_name, local_rank)
    if world_size <= 1:
        return DistContext(device=device)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    initialized_here = False
    if not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend, timeout=datetime.timedelta(minutes=30))
        initialized_here = True
    return DistContext(rank=dist.get_rank(), world_size=dist.get_world_size(), device=device, initialized_here=initialized_here)


def teardown_distributed(context: DistContext) -> None:
    if context.initialized_here and dist.is_initialized():
        dist.destroy_process_group()


def any_rank_true(flags: list[bool], context: DistContext) -> list[bool]:
    """Each flag, True on every rank when it is set on at least one (keeps ranks in lockstep)."""
    if not context.is_distributed:
        return [bool(f) for f in flags]
    values = torch.tensor([1.0 if f else 0.0 for f in flags], device=context.device)
    dist.all_reduce(values, op=dist.ReduceOp.MAX)
    return [bool(v > 0) for v in values.tolist()]


def sum_across_ranks(values: dict[str, float], context: DistContext) -> dict[str, float]:
    """Element-wise sum of a dict of floats over all ranks (same keys on every rank)."""
    if not context.is_distributed or not values:
        return dict(values)
    keys = sorted(values)
    packed = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64, device=context.device)
    dist.all_reduce(packed, op=dist.ReduceOp.SUM)
    return dict(zip(keys, packed.tolist()))


def gather_to_main(obj, context: DistContext) -> list:
    """Every rank's object, in rank order, on every rank ([obj] when not distributed)."""
    if not context.is_distributed:
        return [obj]
    gathered = [None] * context.world_size
    dist.all_gather_object(gathered, obj)
    return gathered


def barrier(context: DistContext) -> None:
    if context.is_distributed:
        dist.barrier()
