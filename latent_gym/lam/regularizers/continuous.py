"""Continuous regularizers: AE (none), VAE (KL), Sparsity (+ VCM) and SIGReg (Epps-Pulley).

Each implements the paper's Methodology equation literally; squared norms are sums over the
latent dimensions and every per-sample term is averaged over the batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from latent_gym.config_checks import check_int, check_number
from latent_gym.lam.registries import REGULARIZERS
from latent_gym.lam.regularizers.base import NoOptions, PassThroughLatent, Regularizer

# Log-variance range of the VAE head: keeps exp() finite early in training.
_LOGVAR_RANGE = (-30.0, 20.0)


@REGULARIZERS.register("ae", config=NoOptions, recommended_weight=0.0)
class AERegularizer(PassThroughLatent, Regularizer):
    """AE: the deterministic IDM output is the latent action; L_reg = 0."""

    def forward(self, h):
        self._check(h)
        return h, {"loss": h.new_zeros(())}


@REGULARIZERS.register("vae", config=NoOptions, recommended_weight=1e-7)
class VAERegularizer(Regularizer):
    """VAE: the IDM outputs [mean, log-variance]; z is a reparameterized sample in training and
    the mean in eval; L_reg = KL(N(mu, diag sigma^2) || N(0, I)) summed over d_z."""

    @property
    def input_dim(self) -> int:
        return 2 * self.latent_dim

    def forward(self, h):
        self._check(h)
        mean, log_var = h.split(self.latent_dim, dim=1)
        log_var = log_var.clamp(*_LOGVAR_RANGE)
        std = torch.exp(0.5 * log_var)
        z = mean + std * torch.randn_like(mean) if self.training else mean
        kl = 0.5 * (mean.square() + log_var.exp() - log_var - 1.0).sum(dim=1).mean()
        return z, {"loss": kl, "kl": kl.detach(), "posterior_std": std.mean().detach()}

    def latent(self, h):
        self._check(h)
        return h[:, : self.latent_dim]


@dataclass(frozen=True)
class SparsityConfig:
    """Coefficients of the Sparsity regularizer (the paper's values by default)."""

    lambda_l1: float = 0.01
    """lambda_l1 of the energy E(z)."""
    lambda_l2: float = 1.0
    """lambda_l2 of the energy E(z)."""
    lambda_v: float = 0.1
    """lambda_V of the VCM variance hinge."""
    lambda_c: float = 0.001
    """lambda_C of the VCM off-diagonal covariance term."""
    lambda_m: float = 0.1
    """lambda_M of the VCM mean term."""
    variance_eps: float = 1e-4
    """Added to the variance inside the square root (keeps its gradient finite; VICReg's 1e-4)."""

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            check_number(name, value, minimum=0.0)


@REGULARIZERS.register("sparsity", config=SparsityConfig, recommended_weight=1e-5)
class SparsityRegularizer(PassThroughLatent, Regularizer):
    """Sparsity: L_reg = L_VCM + mean_i E(Z_i), with
    E(z) = l2 * max(sqrt(d_z) - ||z||_2^2, 0) + l1 * ||z||_1 and
    L_VCM = V/d_z sum_d max(1 - sqrt(Var Z_d), 0) + C/(d_z(d_z-1)) sum_{i!=j} Cov(Z)_ij^2
            + M/(N d_z) sum_ij Z_ij (the paper's equations; the mean term is signed as written).

    Var and Cov use the unbiased (N - 1) batch estimate; ``variance_eps`` inside the square
    root keeps its gradient finite for collapsed dimensions (VICReg's 1e-4).
    """

    def __init__(self, latent_dim: int, options: SparsityConfig = SparsityConfig(), seed: int = 0) -> None:
        super().__init__(latent_dim)
        self.lambda_l1, self.lambda_l2 = float(options.lambda_l1), float(options.lambda_l2)
        self.lambda_v, self.lambda_c, self.lambda_m = float(options.lambda_v), float(options.lambda_c), float(options.lambda_m)
        self.variance_eps = float(options.variance_eps)

    def forward(self, h):
        self._check(h)
        z = h
        n, d = z.shape
        magnitude = z.abs()
        l1_norm = magnitude.sum(dim=1)
        energy = (self.lambda_l2 * torch.relu(math.sqrt(d) - z.square().sum(dim=1)) + self.lambda_l1 * l1_norm).mean()
        zero = z.new_zeros(())
        variance_term = covariance_term = zero
        if n > 1:
            std = torch.sqrt(z.var(dim=0, unbiased=True) + self.variance_eps)
            variance_term = self.lambda_v * torch.relu(1.0 - std).mean()
            if d > 1:
                centered = z - z.mean(dim=0, keepdim=True)
                cov = centered.T @ centered / (n - 1)
                off_diagonal = cov - torch.diag_embed(torch.diagonal(cov))
                covariance_term = self.lambda_c * off_diagonal.square().sum() / (d * (d - 1))
        mean_term = self.lambda_m * z.mean()
        vcm = variance_term + covariance_term + mean_term
        loss = vcm + energy
        return z, {
            "loss": loss,
            "energy": energy.detach(),
            "vcm": vcm.detach(),
            "vcm_variance": variance_term.detach(),
            "vcm_covariance": covariance_term.detach(),
            "vcm_mean": mean_term.detach(),
            "l1": l1_norm.mean().detach(),
            "active_fraction": (magnitude > 1e-2).float().mean().detach(),
        }


def epps_pulley(h: torch.Tensor, t_max: float = 3.0, num_points: int = 17) -> torch.Tensor:
    """Epps-Pulley statistic of each column of ``h`` (N, M) against N(0, 1).

    T(h) = N * integral over R of |phi_N(t) - exp(-t^2/2)|^2 * exp(-t^2/2) dt, where phi_N is
    the empirical characteristic function mean_n exp(i t h_n). The integrand is even in t, so
    the integral is twice a trapezoid rule over [0, t_max] with ``num_points`` nodes (LeJEPA's
    quadrature). Returns (M,).
    """
    if h.ndim != 2:
        raise ValueError(f"epps_pulley expects samples (N, M), got {tuple(h.shape)}")
    n = h.shape[0]
    t = torch.linspace(0.0, t_max, num_points, dtype=h.dtype, device=h.device)
    gaussian_cf = torch.exp(-0.5 * t.square())
    phase = h.unsqueeze(-1) * t  # (N, M, T)
    real = torch.cos(phase).mean(dim=0)
    imag = torch.sin(phase).mean(dim=0)
    squared_error = (real - gaussian_cf).square() + imag.square()  # |phi_N - phi|^2, (M, T)
    step = t_max / (num_points - 1)
    trapezoid = torch.full((num_points,), step, dtype=h.dtype, device=h.device)
    trapezoid[0] = trapezoid[-1] = step / 2
    return n * 2.0 * (squared_error * gaussian_cf) @ trapezoid


@dataclass(frozen=True)
class SIGRegConfig:
    """Options of SIGReg."""

    num_projections: int = 256
    """M, random unit directions drawn fresh every training step."""
    t_max: float = 3.0
    """Upper end of the Epps-Pulley integration grid [0, t_max]."""
    num_points: int = 17
    """Trapezoid nodes of the Epps-Pulley integral, odd."""

    def __post_init__(self) -> None:
        check_int("num_projections", self.num_projections)
        check_number("t_max", self.t_max, minimum=1e-6)
        check_int("num_points", self.num_points, minimum=3)
        if self.num_points % 2 == 0:
            raise ValueError(f"num_points must be odd, got {self.num_points!r}")


@REGULARIZERS.register("sigreg", config=SIGRegConfig, recommended_weight=1e-3)
class SIGRegRegularizer(PassThroughLatent, Regularizer):
    """SIGReg: L_reg = mean over M random unit directions u of T(Z u), T the Epps-Pulley
    statistic. Directions are drawn fresh every training step from a generator seeded by
    (seed, step), so runs are reproducible and data-parallel ranks agree."""

    def __init__(self, latent_dim: int, options: SIGRegConfig = SIGRegConfig(), seed: int = 0) -> None:
        super().__init__(latent_dim)
        self.num_projections, self.t_max, self.num_points = options.num_projections, options.t_max, options.num_points
        self.seed = seed
        self.register_buffer("step", torch.zeros((), dtype=torch.long))

    def directions(self) -> torch.Tensor:
        """The (d_z, M) unit directions of the current step."""
        generator = torch.Generator().manual_seed(self.seed * 1_000_003 + int(self.step))
        directions = torch.randn(self.latent_dim, self.num_projections, generator=generator)
        return directions / directions.norm(dim=0, keepdim=True)

    def forward(self, h):
        self._check(h)
        directions = self.directions().to(device=h.device, dtype=h.dtype)
        statistics = epps_pulley(h @ directions, self.t_max, self.num_points)
        if self.training:
            self.step += 1
        loss = statistics.mean()
        return h, {"loss": loss, "epps_pulley_max": statistics.max().detach()}
