"""VQ-VAE regularizer: nearest-codebook quantization with a straight-through gradient."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.distributed as dist

from latent_gym.config_checks import check_int, check_number
from latent_gym.lam.registries import REGULARIZERS
from latent_gym.lam.regularizers.base import Regularizer

# Running assignment counts decay at this rate per training step (for dead-code detection).
_USAGE_DECAY = 0.99
# Laplace smoothing of EMA cluster sizes (keeps empty clusters from dividing by zero).
_EMA_EPS = 1e-5


@dataclass(frozen=True)
class VQConfig:
    """Options of the VQ-VAE codebook."""

    codebook_size: int = 64
    """Number of codebook entries e_k."""
    beta: float = 0.25
    """Commitment weight beta_vq in ||sg[z]-e_k||^2 + beta ||z-sg[e_k]||^2."""
    ema_decay: float | None = None
    """None: the codebook learns from the codebook loss term; a decay in (0, 1) (e.g. 0.99):
    the codebook follows exponential moving averages of its assigned latents instead."""
    dead_code_threshold: float = 0.01
    """A code whose running assignments per batch fall below this is restarted from a batch
    latent; 0 disables restarts."""

    def __post_init__(self) -> None:
        check_int("codebook_size", self.codebook_size, minimum=2)
        check_number("beta", self.beta, minimum=0.0)
        if self.ema_decay is not None and (
            isinstance(self.ema_decay, bool) or not isinstance(self.ema_decay, (int, float)) or not 0.0 < self.ema_decay < 1.0
        ):
            raise ValueError(f"ema_decay must be None or in (0, 1), got {self.ema_decay!r}")
        check_number("dead_code_threshold", self.dead_code_threshold, minimum=0.0)


@REGULARIZERS.register("vq", config=VQConfig, recommended_weight=1.0)
class VQRegularizer(Regularizer):
    """z_q = e_k with k = argmin_k ||z - e_k||; L_reg = ||sg[z] - e_k||^2 + beta ||z - sg[e_k]||^2.

    With ``ema_decay`` set, the codebook is not trained by gradients but follows exponential
    moving averages of the latents assigned to each code (the codebook term is then reported
    but carries no gradient). Codes whose running assignments per batch fall below
    ``dead_code_threshold`` are restarted at random latents of the current batch.
    Statistics: ``usage`` (fraction of codes used in the batch), ``perplexity`` (exp of the
    entropy of the batch's code histogram) and ``restarts`` (codes restarted this step).
    """

    def __init__(self, latent_dim: int, options: VQConfig = VQConfig(), seed: int = 0) -> None:
        super().__init__(latent_dim)
        codebook_size, ema_decay = options.codebook_size, options.ema_decay
        dead_code_threshold = options.dead_code_threshold
        self.codebook_size, self.beta = codebook_size, float(options.beta)
        self.ema_decay, self.dead_code_threshold = ema_decay, float(dead_code_threshold)
        initial = torch.randn(codebook_size, latent_dim)
        if ema_decay is None:
            self.codebook = torch.nn.Parameter(initial)
        else:
            self.register_buffer("codebook", initial)
            self.register_buffer("ema_cluster_size", torch.ones(codebook_size))
            self.register_buffer("ema_embed_sum", initial.clone())
        self.register_buffer("usage", torch.ones(codebook_size))
        # Codes start at latents of the first training batch (random N(0, I) codes would sit
        # far from an untrained IDM's outputs and collapse onto one code).
        self.register_buffer("initialized", torch.zeros((), dtype=torch.bool))

    def nearest_codes(self, h: torch.Tensor) -> torch.Tensor:
        """Index of the nearest codebook entry for each row of h (B, d_z)."""
        codebook = self.codebook.detach()
        distances = h.detach().square().sum(1, keepdim=True) - 2 * h.detach() @ codebook.T + codebook.square().sum(1)
        return distances.argmin(dim=1)

    def latent(self, h):
        self._check(h)
        return self.codebook[self.nearest_codes(h)]

    def forward(self, h):
        self._check(h)
        if self.training and not bool(self.initialized):
            self._initialize_from(h.detach())
        codes = self.nearest_codes(h)
        quantized = self.codebook[codes]
        codebook_loss = (h.detach() - quantized).square().sum(dim=1).mean()
        commitment_loss = (h - quantized.detach()).square().sum(dim=1).mean()
        loss = codebook_loss + self.beta * commitment_loss
        z = h + (quantized - h).detach()  # straight-through: forward e_k, backward identity

        counts = torch.bincount(codes, minlength=self.codebook_size).to(h.dtype)
        probabilities = counts / counts.sum()
        perplexity = torch.exp(-(probabilities * torch.log(probabilities.clamp_min(1e-12))).sum())
        restarts = 0
        if self.training:
            with torch.no_grad():
                # Under data parallelism the statistics are averaged over ranks so every
                # replica updates and restarts the same codes.
                mean_counts = _mean_over_ranks(counts.clone())
                if self.ema_decay is not None:
                    self._ema_update(h.detach(), codes, mean_counts)
                self.usage.mul_(_USAGE_DECAY).add_(mean_counts, alpha=1.0 - _USAGE_DECAY)
                restarts = self._restart_dead_codes(h.detach())
        return z, {
            "loss": loss,
            "codebook_loss": codebook_loss.detach(),
            "commitment_loss": commitment_loss.detach(),
            "usage": (counts > 0).float().mean(),
            "perplexity": perplexity.detach(),
            "restarts": h.new_tensor(float(restarts)),
        }

    @torch.no_grad()
    def _initialize_from(self, h: torch.Tensor) -> None:
        picks = torch.randperm(h.shape[0], device=h.device)[: self.codebook_size]
        if picks.numel() < self.codebook_size:  # small batch: reuse latents, jittered apart
            picks = torch.randint(0, h.shape[0], (self.codebook_size,), device=h.device)
        start = h[picks] + 0.01 * h.std() * torch.randn_like(h[picks])
        if _distributed():
            dist.broadcast(start, src=0)
        codebook = self.codebook.data  # Parameter or buffer: write without autograd
        codebook.copy_(start)
        if self.ema_decay is not None:
            self.ema_embed_sum.copy_(start)
        self.initialized.fill_(True)

    def _ema_update(self, h: torch.Tensor, codes: torch.Tensor, counts: torch.Tensor) -> None:
        decay = self.ema_decay
        embed_sum = _mean_over_ranks(torch.zeros_like(self.ema_embed_sum).index_add_(0, codes, h))
        self.ema_cluster_size.mul_(decay).add_(counts, alpha=1 - decay)
        self.ema_embed_sum.mul_(decay).add_(embed_sum, alpha=1 - decay)
        total = self.ema_cluster_size.sum()
        smoothed = (self.ema_cluster_size + _EMA_EPS) / (total + self.codebook_size * _EMA_EPS) * total
        self.codebook.copy_(self.ema_embed_sum / smoothed.unsqueeze(1))

    def _restart_dead_codes(self, h: torch.Tensor) -> int:
        if self.dead_code_threshold <= 0:
            return 0
        dead = torch.nonzero(self.usage < self.dead_code_threshold).flatten()
        if dead.numel() == 0:
            return 0
        replacements = h[torch.randint(0, h.shape[0], (dead.numel(),), device=h.device)]
        codebook = self.codebook.data  # Parameter or buffer: write without autograd
        codebook[dead] = replacements
        self.usage[dead] = 1.0
        if self.ema_decay is not None:
            self.ema_cluster_size[dead] = 1.0
            self.ema_embed_sum[dead] = replacements
        if _distributed():
            # Every rank restarts from its own batch; rank 0's choice wins so replicas agree.
            for tensor in (codebook, self.usage, *((self.ema_cluster_size, self.ema_embed_sum) if self.ema_decay else ())):
                dist.broadcast(tensor, src=0)
        return int(dead.numel())


def _distributed() -> bool:
    return dist.is_available() and dist.is_initialized()


def _mean_over_ranks(tensor: torch.Tensor) -> torch.Tensor:
    if _distributed():
        dist.all_reduce(tensor)
        tensor /= dist.get_world_size()
    return tensor
