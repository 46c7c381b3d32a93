"""Consecutive-frame differences Delta_t = Delta(o_t+1, o_t): RGB, feature (DINO) and flow."""

from __future__ import annotations

import torch
from torch import nn

from latent_gym.lam.deltas.features import RandomConvFeatures, build_feature_encoder
from latent_gym.lam.deltas.flow import FlowEstimator
from latent_gym.lam.deltas.stand_ins import StandInWarning
from latent_gym.lam.registries import DELTAS

__all__ = [
    "FeatureDelta",
    "FlowDelta",
    "FlowEstimator",
    "RGBDelta",
    "RandomConvFeatures",
    "StandInWarning",
    "build_delta",
    "build_feature_encoder",
]


@DELTAS.register("rgb")
class RGBDelta(nn.Module):
    """o_t+1 - o_t (3 channels, in [-1, 1])."""

    def __init__(self, config) -> None:
        super().__init__()
        self.channels, self.size = 3, config.image_size

    @torch.no_grad()
    def forward(self, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None) -> torch.Tensor:
        return next_obs - obs


@DELTAS.register("dino", uses_feature_encoder=True)
class FeatureDelta(nn.Module):
    """F(o_t+1) - F(o_t) for the frozen feature encoder F (its channels and grid)."""

    def __init__(self, config) -> None:
        super().__init__()
        self.features = build_feature_encoder(config)
        self.channels, self.size = self.features.channels, self.features.output_size

    @torch.no_grad()
    def forward(self, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None) -> torch.Tensor:
        return self.features(next_obs) - self.features(obs)


@DELTAS.register("flow", needs_flow=True)
class FlowDelta(nn.Module):
    """Optical flow o_t -> o_t+1 in units of the image side (pixels / image_size)."""

    def __init__(self, config) -> None:
        super().__init__()
        self.flow_estimator = FlowEstimator(config.flow_backend, config.raft_weights, config.raft_model)
        self.channels, self.size = 2, config.image_size

    @torch.no_grad()
    def forward(self, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None) -> torch.Tensor:
        return flow_target(self.flow_estimator, obs, next_obs, flow)


def build_delta(name: str, config) -> nn.Module:
    """The Delta_t module registered as ``name`` for a LAMConfig: ``delta(obs, next_obs[, flow])``
    maps float frames (B, 3, H, W) in [0, 1] to (B, delta.channels, delta.size, delta.size)."""
    return DELTAS[name].target(config)


def flow_target(
    estimator: FlowEstimator, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None
) -> torch.Tensor:
    """Flow in units of the image side; ``flow`` (B, 2, H, W, pixels) skips the estimator
    (precomputed by a data loader)."""
    side = obs.shape[-1]
    if flow is None:
        flow = estimator(obs, next_obs)
    elif flow.shape != (obs.shape[0], 2, side, side):
        raise ValueError(f"precomputed flow must have shape {(obs.shape[0], 2, side, side)}, got {tuple(flow.shape)}")
    return flow.to(device=obs.device, dtype=torch.float32) / side
