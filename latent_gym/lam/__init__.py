"""Latent action models (the paper's Stage I): LAPO, LAOF, CoMo and CFD-AE with AE, VAE,
VQ-VAE, Sparsity and SIGReg regularizers, on a small CNN or a spatiotemporal transformer.

    config = LAMConfig(paradigm="lapo", regularizer="vae", latent_dim=32, image_size=64)
    model = build(config)
    loss, stats = model.compute_loss(obs, next_obs)     # float (B, 3, H, W) in [0, 1]
    save(model, "runs/lam"); model = load("runs/lam")
    z = model.encode(obs_uint8, next_obs_uint8)           # (B, H, W, 3) uint8 -> (B, d_z)
    pred = model.predict(obs_uint8, z)                    # -> (B, H, W, 3) float in [0, 1]
"""

from latent_gym.lam import regularizers
from latent_gym.lam.checkpoint import load, read_checkpoint_info, save
from latent_gym.lam.config import LAMConfig
from latent_gym.lam.deltas import FlowEstimator
from latent_gym.lam.model import CFDAEModel, IDMFDMModel, LatentActionModelModule, build
from latent_gym.lam.protocol import LatentActionModel
from latent_gym.lam.registries import DELTAS, PARADIGMS, REGULARIZERS

__all__ = [
    "CFDAEModel",
    "DELTAS",
    "PARADIGMS",
    "REGULARIZERS",
    "FlowEstimator",
    "IDMFDMModel",
    "LAMConfig",
    "LatentActionModel",
    "LatentActionModelModule",
    "build",
    "load",
    "read_checkpoint_info",
    "regularizers",
    "save",
]
