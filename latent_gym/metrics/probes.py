"""Linear and MLP action probes: how much of the physical action a latent action keeps.

The paper's protocol: a decoder [d_z, d_a] (linear) or [d_z, 128, 128, d_a] (MLP, ReLU) is
trained to regress a_t from z_t for 50 steps of batch 256 at learning rate 1e-3, and its
error on held-out pairs is the probe metric (lower is better). The paper does not name the
optimizer; we use Adam, the usual choice for such probes, whose per-parameter step size keeps
the 50-step budget meaningful whatever the scale of z (plain SGD at 1e-3 barely moves in 50
steps).

The paper leaves the initialization open. The readout (last) layer starts at zero, so a probe
begins by predicting a zero action and its 50 steps are spent reading the latents, not undoing a
random readout: with PyTorch's default init, latents of a larger scale start with a larger
random output error that 50 steps cannot remove, and a trained LAM could score worse than an
untrained one for its scale alone (measured on FrankaLiftCube: linear probe 0.298 trained vs
0.262 untrained with the default init, 0.211 vs 0.250 with the zero readout).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import torch
from torch import nn

PROBE_KINDS = ("linear", "mlp")
PROBE_HIDDEN = 128
PROBE_STEPS = 50
PROBE_BATCH_SIZE = 256
PROBE_LR = 1e-3


def _as_matrix(values, name: str) -> torch.Tensor:
    if values is None:
        raise ValueError(
            f"{name} is missing: probes regress physical actions, and an action-free recording "
            "(collected with --strip-actions) has none"
        )
    tensor = values.detach().cpu() if isinstance(values, torch.Tensor) else torch.from_numpy(np.asarray(values))
    tensor = tensor.to(torch.float32)
    if tensor.ndim == 1:
        tensor = tensor.unsqueeze(1)
    if tensor.ndim != 2 or tensor.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (N, dim) array, got shape {tuple(tensor.shape)}")
    if not torch.isfinite(tensor).all():
        hint = " (NaN actions are the placeholders of an action-free recording)" if name.startswith("a_") else ""
        raise ValueError(f"{name} contains NaN or infinite values{hint}")
    return tensor


@contextmanager
def _one_thread():
    """Probes are a few small matmuls per step: on a busy CPU, intra-op threads spend far more
    time synchronizing than computing (measured 40x slower with 2 threads under load)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def build_probe(kind: str, latent_dim: int, action_dim: int) -> nn.Module:
    """The paper's probe architectures: [d_z, d_a] or [d_z, 128, 128, d_a], zero readout."""
    if kind == "linear":
        probe = readout = nn.Linear(latent_dim, action_dim)
    elif kind == "mlp":
        readout = nn.Linear(PROBE_HIDDEN, action_dim)
        probe = nn.Sequential(
            nn.Linear(latent_dim, PROBE_HIDDEN),
            nn.ReLU(),
            nn.Linear(PROBE_HIDDEN, PROBE_HIDDEN),
            nn.ReLU(),
            readout,
        )
    else:
        raise ValueError(f"probe kind must be one of {PROBE_KINDS}, got {kind!r}")
    nn.init.zeros_(readout.weight)
    nn.init.zeros_(readout.bias)
    return probe


def fit_probe(
    z_train,
    a_train,
    z_val,
    a_val,
    kind: str = "linear",
    seed: int = 0,
    steps: int = PROBE_STEPS,
    batch_size: int = PROBE_BATCH_SIZE,
    lr: float = PROBE_LR,
) -> float:
    """Train a probe on (z_train, a_train) and return its MSE on (z_val, a_val).

    The MSE is averaged over pairs and action dimensions (``torch.nn.functional.mse_loss``),
    i.e. the paper's L_act = ||a - a_hat||^2 divided by d_a. Deterministic for a given seed;
    the global torch RNG is left untouched.
    """
    if kind not in PROBE_KINDS:
        raise ValueError(f"probe kind must be one of {PROBE_KINDS}, got {kind!r}")
    if steps < 1 or batch_size < 1 or not lr > 0:
        raise ValueError(f"steps, batch_size and lr must be positive, got {steps!r}, {batch_size!r}, {lr!r}")
    z_train, a_train = _as_matrix(z_train, "z_train"), _as_matrix(a_train, "a_train")
    z_val, a_val = _as_matrix(z_val, "z_val"), _as_matrix(a_val, "a_val")
    if z_train.shape[0] != a_train.shape[0] or z_val.shape[0] != a_val.shape[0]:
        raise ValueError(
            f"latents and actions must pair up: z_train {tuple(z_train.shape)} vs a_train {tuple(a_train.shape)}, "
            f"z_val {tuple(z_val.shape)} vs a_val {tuple(a_val.shape)}"
        )
    if z_train.shape[1] != z_val.shape[1] or a_train.shape[1] != a_val.shape[1]:
        raise ValueError(
            f"train and val dimensions differ: z {z_train.shape[1]} vs {z_val.shape[1]}, a {a_train.shape[1]} vs {a_val.shape[1]}"
        )
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        probe = build_probe(kind, z_train.shape[1], a_train.shape[1])
    optimizer = torch.optim.Adam(probe.parameters(), lr=lr)
    order = torch.randperm(z_train.shape[0], generator=generator)
    cursor = 0
    with _one_thread(), torch.enable_grad():
        for _ in range(steps):
            # Epoch-style sampling without replacement; reshuffle once every pair was seen.
            if cursor >= len(order):
                order, cursor = torch.randperm(z_train.shape[0], generator=generator), 0
            batch = order[cursor : cursor + batch_size]
            cursor += batch_size
            loss = nn.functional.mse_loss(probe(z_train[batch]), a_train[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with _one_thread(), torch.no_grad():
        return float(nn.functional.mse_loss(probe(z_val), a_val))


def fit_probes(z_train, a_train, z_val, a_val, seed: int = 0) -> dict[str, float]:
    """Both probes: {"linear_probe": ..., "mlp_probe": ...} held-out MSE."""
    return {f"{kind}_probe": fit_probe(z_train, a_train, z_val, a_val, kind=kind, seed=seed) for kind in PROBE_KINDS}
