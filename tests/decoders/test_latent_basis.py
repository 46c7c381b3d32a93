"""LatentBasis: the whitened principal box of annotated latents, its maps and its checkpoint."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from latent_gym.decoders import LatentBasis, fit_latent_basis, load_latent_basis

VARIANCES = np.array([0.16, 0.04, 0.01, 0.0025, 0.0])
"""A known spectrum: shares 0.75, 0.19, 0.05, 0.01, 0 (cumulative 0.75, 0.94, 0.99, 1, 1)."""


def rotation(dimension: int, seed: int) -> np.ndarray:
    return np.linalg.qr(np.random.default_rng(seed).normal(size=(dimension, dimension)))[0]


def known_latents(points: int = 100_000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Latents (N, 5) with covariance ``R diag(VARIANCES) R^T`` around a centre inside the unit box, and R
    (not clipped to the box: clipping would give the empty direction some variance)."""
    rng = np.random.default_rng(seed)
    turn = rotation(len(VARIANCES), seed + 1)
    latents = np.array([0.1, -0.2, 0.0, 0.3, -0.1]) + rng.normal(0, np.sqrt(VARIANCES), (points, len(VARIANCES))) @ turn.T
    return latents, turn


def test_the_basis_is_orthonormal_and_follows_the_data_s_principal_directions():
    latents, turn = known_latents()
    basis = fit_latent_basis(latents, components=3)
    components = basis.components.numpy()
    np.testing.assert_allclose(components @ components.T, np.eye(3), atol=1e-5)
    # the i-th principal direction is the i-th rotated axis (up to sign)
    np.testing.assert_allclose(np.abs(np.sum(components * turn[:, :3].T, axis=1)), 1.0, atol=1e-3)
    np.testing.assert_allclose(basis.scales.numpy(), 2.0 * np.sqrt(VARIANCES[:3]), rtol=0.02)
    np.testing.assert_allclose(basis.explained_variance.numpy(), VARIANCES[:3] / VARIANCES.sum(), atol=0.005)


@pytest.mark.parametrize(("threshold", "dimension"), [(0.7, 1), (0.9, 2), (0.98, 3), (1.0, 4)])
def test_the_dimension_follows_the_explained_variance_threshold(threshold, dimension):
    latents, _ = known_latents()
    basis = fit_latent_basis(latents, explained_variance=threshold)
    assert basis.dimension == dimension and basis.latent_dim == 5
    assert basis.checkpoint_extra["explained_variance_kept"] >= threshold - 1e-6
    assert basis.checkpoint_extra["explained_variance_threshold"] == threshold


def test_a_unit_action_stays_in_the_annotated_range_and_the_clipping_is_needed():
    latents, _ = known_latents(points=2_000)
    basis = fit_latent_basis(latents, components=3, stds=3.0)
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3)), np.float32)
    actions = np.concatenate([corners, 5.0 * corners, np.random.default_rng(0).uniform(-1, 1, (500, 3))])
    units = basis.unit_from_action(actions)
    assert np.all(units >= latents.min(0) - 1e-6) and np.all(units <= latents.max(0) + 1e-6)
    # actions outside the box are clipped to it first
    np.testing.assert_array_equal(basis.unit_from_action(5.0 * corners), basis.unit_from_action(corners))
    raw = basis(torch.from_numpy(corners), clip=False).numpy()
    assert np.any((raw < latents.min(0)) | (raw > latents.max(0))), "3 stds along three directions leave the range somewhere"


def test_the_zero_action_is_the_latents_mean():
    latents, _ = known_latents(points=2_000)
    basis = fit_latent_basis(latents)
    np.testing.assert_allclose(basis.unit_from_action(np.zeros(basis.dimension)), latents.mean(0), atol=1e-6)


def test_latents_in_the_span_round_trip_and_the_rest_is_projected_on_it():
    latents, _ = known_latents(points=2_000)
    basis = fit_latent_basis(latents, components=2)
    mean, components = basis.mean.numpy(), basis.components.numpy()
    actions = np.random.default_rng(1).uniform(-0.4, 0.4, (50, 2)).astype(np.float32)
    in_span = mean + (actions * basis.scales.numpy()) @ components
    np.testing.assert_allclose(basis.action_from_unit(in_span), actions, atol=1e-5)
    np.testing.assert_allclose(basis.unit_from_action(basis.action_from_unit(in_span)), in_span, atol=1e-5)
    off_span = in_span + 0.05 * rotation(5, 3)[:, 4]  # moved partly off the span
    residual = off_span - mean - (basis.action_from_unit(off_span) * basis.scales.numpy()) @ components
    np.testing.assert_allclose(residual @ components.T, 0.0, atol=1e-5)  # what is left is orthogonal to the span


def test_a_refit_of_the_same_latents_gives_the_same_basis():
    latents, _ = known_latents(points=2_000)
    first, second = fit_latent_basis(latents), fit_latent_basis(latents[::-1].copy())
    np.testing.assert_allclose(first.components.numpy(), second.components.numpy(), atol=1e-5)


def test_save_and_load_round_trip_through_both_loaders(tmp_path):
    import latent_gym

    latents, _ = known_latents(points=2_000)
    basis = fit_latent_basis(latents, explained_variance=0.9, stds=1.5)
    directory = basis.save(tmp_path / "basis")
    assert sorted(path.name for path in directory.iterdir()) == ["config.json", "model.safetensors"]
    for loaded in (load_latent_basis(directory), latent_gym.load(directory)):
        assert isinstance(loaded, LatentBasis) and loaded.config == basis.config
        assert loaded.checkpoint_extra == basis.checkpoint_extra
        actions = np.random.default_rng(2).uniform(-1, 1, (10, basis.dimension))
        np.testing.assert_array_equal(loaded.unit_from_action(actions), basis.unit_from_action(actions))


def test_bad_latents_and_sizes_are_refused_naming_the_problem():
    with pytest.raises(ValueError, match="do not vary"):
        fit_latent_basis(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="N >= 2"):
        fit_latent_basis(np.zeros((1, 3)))
    plane = np.random.default_rng(0).normal(size=(100, 2)) @ rotation(4, 0)[:2]
    with pytest.raises(ValueError, match="along 2 directions, fewer than 3"):
        fit_latent_basis(plane, components=3)
    with pytest.raises(ValueError, match="fraction must lie in"):
        fit_latent_basis(plane, explained_variance=1.5)
    basis = fit_latent_basis(plane, components=2)
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(B, 2\)"):
        basis.unit_from_action(np.zeros(4))
