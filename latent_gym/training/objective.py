"""The training objective as an nn.Module, so DDP's forward runs the LAM's own loss.

DDP synchronizes gradients of the parameters used inside its wrapped module's forward; running
``compute_loss`` there (instead of calling it on the bare model) keeps that sync correct for
every paradigm, whichever sub-modules (IDM, FDM, flow decoder, codebook) its loss touches.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

LossFunction = Callable[[nn.Module, dict], object]


def default_compute_loss(model: nn.Module, batch: dict):
    """The LAM's own loss, ``model.compute_loss(obs, next_obs[, flow=...])``, on a collated
    frame-pair batch (uint8 (B, H, W, 3) frames; a precomputed "flow" entry is passed on)."""
    extra = {"flow": batch["flow"]} if "flow" in batch else {}
    return model.compute_loss(batch["obs"], batch["next_obs"], **extra)


def check_loss_output(output) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The one loss contract of models and custom loss functions: ``(loss, stats)``, a scalar
    loss tensor and a dict of scalar tensors. Returns them as 0-d tensors, stats detached;
    nothing is copied to the host (the trainer reduces the statistics once per log interval)."""
    if not (isinstance(output, tuple) and len(output) == 2 and isinstance(output[1], dict)):
        raise TypeError(
            f"compute_loss must return (loss, stats), a scalar tensor and a dict of scalar tensors; got {type(output).__name__}"
        )
    loss, stats = output
    if not isinstance(loss, torch.Tensor) or loss.numel() != 1:
        raise ValueError(f"the loss must be a scalar tensor, got {loss!r}")
    bad = sorted(name for name, value in stats.items() if not isinstance(value, torch.Tensor) or value.numel() != 1)
    if bad:
        raise TypeError(f"statistics {bad} are not scalar tensors: return every statistic as a 0-d tensor")
    return loss.reshape(()), {name: value.detach().reshape(()) for name, value in stats.items()}


class TrainingObjective(nn.Module):
    """``forward(batch) -> (loss, stats)`` around a LAM; the module DDP wraps."""

    def __init__(self, model: nn.Module, compute_loss: LossFunction | None = None):
        super().__init__()
        self.model = model
        self._compute_loss = compute_loss or default_compute_loss

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return check_loss_output(self._compute_loss(self.model, batch))
