"""Regularizer math against direct NumPy evaluations of the paper's formulas."""

import math

import numpy as np
import pytest
import torch

from latent_gym.lam import regularizers
from latent_gym.lam.regularizers import epps_pulley


def test_registry_builds_every_name_and_rejects_unknown():
    for name in ("ae", "vae", "vq", "sparsity", "sigreg"):
        module = regularizers.build(name, latent_dim=4)
        z, info = module(torch.randn(16, module.input_dim))
        assert z.shape == (16, 4) and info["loss"].ndim == 0
    with pytest.raises(ValueError, match=r"regularizer must be one of \['ae', 'vae', .*got 'l0'"):
        regularizers.build("l0", latent_dim=4)
    with pytest.raises(ValueError, match=r"unknown 'vq' regularizer option field\(s\) \['size'\].*'codebook_size'"):
        regularizers.build("vq", latent_dim=4, size=3)


def test_raw_latents_of_wrong_width_are_rejected():
    with pytest.raises(ValueError, match=r"expects raw latents \(B, 8\)"):
        regularizers.build("vae", latent_dim=4)(torch.randn(3, 4))


def test_ae_is_identity_with_zero_loss():
    h = torch.randn(5, 3)
    z, info = regularizers.build("ae", latent_dim=3)(h)
    assert torch.equal(z, h) and float(info["loss"]) == 0.0


def test_vae_kl_matches_closed_form():
    rng = np.random.default_rng(0)
    mean, log_var = rng.normal(size=(6, 4)), rng.normal(scale=0.5, size=(6, 4))
    expected = np.mean(np.sum(0.5 * (mean**2 + np.exp(log_var) - log_var - 1), axis=1))
    module = regularizers.build("vae", latent_dim=4).eval()
    z, info = module(torch.tensor(np.concatenate([mean, log_var], 1), dtype=torch.float64))
    assert float(info["loss"]) == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(z.numpy(), mean)  # eval: the posterior mean


def test_vae_samples_in_training_with_the_posterior_spread():
    module = regularizers.build("vae", latent_dim=2).train()
    h = torch.tensor([[1.0, -2.0, math.log(0.25), math.log(0.25)]]).repeat(20000, 1)
    z, _ = module(h)
    np.testing.assert_allclose(z.mean(0).numpy(), [1.0, -2.0], atol=0.02)
    np.testing.assert_allclose(z.std(0).numpy(), [0.5, 0.5], atol=0.02)


def _numpy_sparsity(z, l1, l2, lv, lc, lm):
    n, d = z.shape
    energy = np.mean(l2 * np.maximum(np.sqrt(d) - np.sum(z**2, 1), 0) + l1 * np.sum(np.abs(z), 1))
    variance = lv / d * np.sum(np.maximum(1 - np.sqrt(np.var(z, axis=0, ddof=1)), 0))
    cov = np.cov(z, rowvar=False)
    off = cov[~np.eye(d, dtype=bool)]
    covariance = lc / (d * (d - 1)) * np.sum(off**2)
    mean = lm / (n * d) * np.sum(z)
    return variance + covariance + mean + energy


@pytest.mark.parametrize("scale", [0.3, 1.5])
def test_sparsity_matches_the_papers_equations(scale):
    rng = np.random.default_rng(1)
    z = rng.normal(scale=scale, size=(64, 6)) + rng.normal(size=(1, 6)) * 0.2
    coefficients = dict(lambda_l1=0.01, lambda_l2=1.0, lambda_v=0.1, lambda_c=0.001, lambda_m=0.1)
    module = regularizers.build("sparsity", latent_dim=6, variance_eps=0.0, **coefficients)
    _, info = module(torch.tensor(z))
    expected = _numpy_sparsity(z, 0.01, 1.0, 0.1, 0.001, 0.1)
    assert float(info["loss"]) == pytest.approx(expected, rel=1e-9)


def test_sparsity_hinges_switch_off_for_spread_out_latents():
    # Norm^2 above sqrt(d) and unit-plus variance: only the L1, covariance and mean terms remain.
    z = np.random.default_rng(2).normal(scale=3.0, size=(256, 4))
    z = z / np.linalg.norm(z, axis=1, keepdims=True) * np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1.5)
    z = torch.tensor(z)
    _, info = regularizers.build("sparsity", latent_dim=4, variance_eps=0.0)(z)
    assert float(info["vcm_variance"]) == 0.0
    assert float(info["energy"]) == pytest.approx(0.01 * float(z.abs().sum(1).mean()), rel=1e-6)


def _numpy_epps_pulley(samples, t_max=3.0, points=17):
    t = np.linspace(0, t_max, points)
    phase = samples[:, None] * t[None]
    ecf_error = (np.cos(phase).mean(0) - np.exp(-(t**2) / 2)) ** 2 + np.sin(phase).mean(0) ** 2
    integrand = ecf_error * np.exp(-(t**2) / 2)
    return len(samples) * 2 * np.trapezoid(integrand, t)


def test_epps_pulley_matches_numpy_trapezoid():
    samples = np.random.default_rng(3).normal(size=(200, 3))
    ours = epps_pulley(torch.tensor(samples)).numpy()
    expected = [_numpy_epps_pulley(samples[:, m]) for m in range(3)]
    np.testing.assert_allclose(ours, expected, rtol=1e-10)


def test_epps_pulley_quadrature_is_close_to_the_full_integral():
    samples = np.random.default_rng(4).uniform(-1, 1, size=500)
    coarse = float(epps_pulley(torch.tensor(samples[:, None]))[0])
    fine = _numpy_epps_pulley(samples, t_max=12.0, points=4001)
    assert coarse == pytest.approx(fine, rel=0.05)


def test_epps_pulley_small_for_gaussian_large_for_uniform_or_shifted():
    rng = np.random.default_rng(5)
    n = 1000
    gaussian = float(epps_pulley(torch.tensor(rng.normal(size=(n, 1))))[0])
    uniform = float(epps_pulley(torch.tensor(rng.uniform(-1.7, 1.7, size=(n, 1)))))
    shifted = float(epps_pulley(torch.tensor(rng.normal(loc=1.0, size=(n, 1))))[0])
    assert gaussian < 1.0  # O(1) under the null hypothesis
    assert uniform > 5 * gaussian and shifted > 50 * gaussian


def test_sigreg_averages_epps_pulley_over_fresh_unit_directions():
    module = regularizers.build("sigreg", latent_dim=5, num_projections=7, seed=3).train()
    z = torch.randn(128, 5, dtype=torch.float64)
    first = module.directions()
    _, info = module(z)
    np.testing.assert_allclose(first.norm(dim=0).numpy(), 1.0, rtol=1e-6)
    expected = epps_pulley(z @ first.double()).mean()
    assert float(info["loss"]) == pytest.approx(float(expected), rel=1e-6)
    assert not torch.allclose(module.directions(), first)  # a new step draws new directions
    replay = regularizers.build("sigreg", latent_dim=5, num_projections=7, seed=3)
    assert torch.equal(replay.directions(), first)  # reproducible from (seed, step)


def test_sigreg_penalizes_collapsed_latents_more_than_gaussian_ones():
    module = regularizers.build("sigreg", latent_dim=8, num_projections=64).eval()
    _, gaussian = module(torch.randn(512, 8))
    _, collapsed = module(torch.zeros(512, 8) + 0.01 * torch.randn(512, 8))
    assert float(collapsed["loss"]) > 20 * float(gaussian["loss"])


def _vq(**kwargs):
    module = regularizers.build("vq", latent_dim=2, codebook_size=4, **kwargs)
    with torch.no_grad():
        module.codebook.copy_(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]]))
    module.initialized.fill_(True)
    return module


def test_vq_quantizes_to_nearest_code_with_paper_loss_and_straight_through():
    module = _vq(beta=0.25, dead_code_threshold=0.0).train()
    h = torch.tensor([[0.1, 0.1], [0.9, 0.2], [0.2, 0.8], [0.7, 0.1]], requires_grad=True)
    z, info = module(h)
    codes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(z.detach().numpy(), codes, atol=1e-7)
    squared = np.sum((h.detach().numpy() - codes) ** 2, axis=1).mean()
    assert float(info["loss"].detach()) == pytest.approx(squared * 1.25, rel=1e-6)
    z.sum().backward(retain_graph=True)
    np.testing.assert_allclose(h.grad.numpy(), 1.0)  # straight-through: dz/dh = identity
    h.grad = None
    info["loss"].backward()  # only the commitment term reaches the encoder output
    np.testing.assert_allclose(h.grad.numpy(), 2 * 0.25 * (h.detach().numpy() - codes) / 4, rtol=1e-5)


def test_vq_usage_and_perplexity_from_the_code_histogram():
    module = _vq(dead_code_threshold=0.0).eval()
    h = torch.tensor([[0.0, 0.0], [0.1, 0.0], [1.0, 0.1], [0.0, 0.9]])  # codes 0, 0, 1, 2
    _, info = module(h)
    p = np.array([0.5, 0.25, 0.25])
    assert float(info["usage"]) == pytest.approx(3 / 4)
    assert float(info["perplexity"]) == pytest.approx(math.exp(-np.sum(p * np.log(p))), rel=1e-6)


def test_vq_eval_returns_the_code_itself():
    module = _vq().eval()
    z, _ = module(torch.tensor([[4.0, 4.5]]))
    assert torch.equal(z, torch.tensor([[5.0, 5.0]]))


def test_vq_restarts_dead_codes_from_batch_latents():
    module = _vq(dead_code_threshold=0.5).train()
    module.usage.copy_(torch.tensor([1.0, 1.0, 1.0, 0.1]))  # code 3 has gone unused
    h = torch.tensor([[0.2, 0.1], [0.8, 0.1], [0.1, 0.7]])
    _, info = module(h)
    assert float(info["restarts"]) == 1.0
    restarted = module.codebook[3].detach()
    assert any(torch.allclose(restarted, row) for row in h)
    assert float(module.usage[3]) == 1.0


def test_vq_first_training_batch_initializes_the_codebook():
    module = regularizers.build("vq", latent_dim=3, codebook_size=4)
    h = torch.randn(32, 3) * 10 + 50
    module.train()(h)
    distances = torch.cdist(module.codebook.detach(), h).min(dim=1).values
    assert bool(module.initialized) and float(distances.max()) < 1.0


def test_vq_ema_moves_codes_toward_assigned_means():
    module = _vq(ema_decay=0.5, dead_code_threshold=0.0).train()
    with torch.no_grad():
        module.ema_embed_sum.copy_(module.codebook)
    h = torch.tensor([[0.9, 0.3], [1.1, 0.3]])  # both assigned to code 1 at (1, 0)
    module(h)
    assert isinstance(module.codebook, torch.Tensor) and not isinstance(module.codebook, torch.nn.Parameter)
    moved = module.codebook[1]
    assert 0.0 < float(moved[1]) < 0.3 and float(moved[0]) == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("name", regularizers.REGULARIZERS.names())
def test_inference_latent_equals_the_eval_forward(name):
    module = regularizers.build(name, latent_dim=4)
    module(torch.randn(32, module.input_dim))  # a training step (VQ: codebook starts at these latents)
    module.eval()
    h = torch.randn(16, module.input_dim)
    z, _ = module(h)
    torch.testing.assert_close(module.latent(h), z, rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="expects raw latents"):
        module.latent(torch.randn(3, module.input_dim + 1))


def test_a_new_regularizer_gets_its_eval_forward_as_latent_by_default():
    class Halving(regularizers.Regularizer):
        def forward(self, h):
            self._check(h)
            scale = 1.0 if self.training else 0.5
            return h * scale, {"loss": h.new_zeros(())}

    module = Halving(latent_dim=3).train()
    h = torch.randn(4, 3)
    torch.testing.assert_close(module.latent(h), 0.5 * h)
    assert module.training  # the flag is restored
