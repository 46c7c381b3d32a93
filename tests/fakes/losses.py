"""The loss of every optimizer step of a run, as behaviour-unchanged tests compare them."""

from __future__ import annotations

import torch


def record_losses(monkeypatch) -> list[float]:
    """Patch ``Tensor.backward`` to append each backpropagated loss (as a float) to the returned
    list: it sees every training loop, whatever its idiom, without a hook inside the loop."""
    real, losses = torch.Tensor.backward, []

    def backward(self, *args, **kwargs):
        losses.append(float(self.detach()))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(torch.Tensor, "backward", backward)
    return losses
