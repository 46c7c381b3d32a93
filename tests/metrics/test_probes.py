import numpy as np
import pytest
import torch

from latent_gym.data import split_episodes
from latent_gym.metrics import build_probe, fit_probe, fit_probes


@pytest.fixture
def latent_pairs(rng):
    """z ~ N(0, I) in 16 dims; actions a linear function of z (4 dims)."""
    z = rng.normal(size=(1200, 16)).astype(np.float32)
    weights = rng.normal(size=(16, 4)).astype(np.float32) / 4
    return z, z @ weights


def test_architectures_follow_the_paper():
    linear = build_probe("linear", 16, 4)
    assert [tuple(p.shape) for p in linear.parameters()] == [(4, 16), (4,)]
    mlp = build_probe("mlp", 16, 4)
    shapes = [tuple(p.shape) for p in mlp.parameters() if p.ndim == 2]
    assert shapes == [(128, 16), (128, 128), (4, 128)]


@pytest.mark.parametrize("kind", ["linear", "mlp"])
def test_probe_readout_starts_at_zero_whatever_the_latent_scale(kind):
    probe = build_probe(kind, 16, 4)
    large_latents = 100 * torch.randn(8, 16)
    assert torch.equal(probe(large_latents), torch.zeros(8, 4))


@pytest.mark.parametrize("kind", ["linear", "mlp"])
def test_probe_scale_of_latents_does_not_penalize_information(latent_pairs, kind):
    # The same information at 10x the scale must not probe worse than it does at scale 1
    # by more than noise (a random readout would start 100x further off).
    z, actions = latent_pairs
    train, val = split_episodes(len(z), 0.2, seed=0)  # i.i.d. pairs: one per "episode"
    unit = fit_probe(z[train], actions[train], z[val], actions[val], kind=kind)
    scaled = fit_probe(10 * z[train], actions[train], 10 * z[val], actions[val], kind=kind)
    assert scaled < 1.5 * unit


@pytest.mark.parametrize("kind", ["linear", "mlp"])
def test_probe_recovers_a_learnable_map_better_than_random_targets(latent_pairs, rng, kind):
    z, actions = latent_pairs
    train, val = split_episodes(len(z), 0.2, seed=0)  # i.i.d. pairs: one per "episode"
    learnable = fit_probe(z[train], actions[train], z[val], actions[val], kind=kind)
    # Same target distribution, but no relation to z: nothing to learn.
    shuffled = actions[rng.permutation(len(actions))]
    unrelated = fit_probe(z[train], shuffled[train], z[val], shuffled[val], kind=kind)
    # 50 Adam steps at lr 1e-3 move a linear probe only a little from its initialization
    # (the paper's protocol); the MLP's wider first layer learns much more in that budget.
    assert learnable < (0.85 if kind == "mlp" else 0.97) * unrelated
    if kind == "mlp":
        assert learnable < 0.5 * actions.var(axis=0).mean()


def test_longer_training_fits_the_linear_map(latent_pairs):
    z, actions = latent_pairs
    train, val = split_episodes(len(z), 0.2, seed=0)  # i.i.d. pairs: one per "episode"
    error = fit_probe(z[train], actions[train], z[val], actions[val], kind="linear", steps=1500, lr=1e-2)
    assert error < 0.05 * actions.var(axis=0).mean()


def test_probe_is_seeded_and_leaves_global_rng_alone(latent_pairs):
    z, actions = latent_pairs
    torch.manual_seed(123)
    expected_next = torch.rand(1)
    torch.manual_seed(123)
    first = fit_probe(z[:1000], actions[:1000], z[1000:], actions[1000:], kind="mlp", seed=3)
    assert torch.equal(torch.rand(1), expected_next)
    again = fit_probe(z[:1000], actions[:1000], z[1000:], actions[1000:], kind="mlp", seed=3)
    other = fit_probe(z[:1000], actions[:1000], z[1000:], actions[1000:], kind="mlp", seed=4)
    assert first == again and first != other


def test_fit_probes_reports_both(latent_pairs):
    z, actions = latent_pairs
    results = fit_probes(z[:300], actions[:300], z[300:400], actions[300:400])
    assert set(results) == {"linear_probe", "mlp_probe"} and all(value > 0 for value in results.values())


def test_bad_inputs_name_the_problem(latent_pairs):
    z, actions = latent_pairs
    with pytest.raises(ValueError, match="probe kind must be one of"):
        fit_probe(z, actions, z, actions, kind="cubic")
    with pytest.raises(ValueError, match="pair up"):
        fit_probe(z[:10], actions[:9], z, actions)
    with pytest.raises(ValueError, match="dimensions differ"):
        fit_probe(z, actions, z[:, :8], actions)
    bad = z.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="z_train contains NaN"):
        fit_probe(bad, actions, z, actions)
    with pytest.raises(ValueError, match="non-empty"):
        fit_probe(z[:0], actions[:0], z, actions)
