"""Consecutive-frame differences Delta_t = Delta(o_t+1, o_t): RGB, feature (DINO) and flow."""

from __future__ import annotations

import torch
from torch import nn

from latent_gym.lam.deltas.features import RandomConvFeatures, build_feature_encoder
from latent_gym.lam.deltas.flow import FlowEstimator
from latent_gym.lam.deltas.stand_ins import StandInWarning

__all__ = ["DeltaExtractor", "FlowEstimator", "RandomConvFeatures", "StandInWarning", "build_feature_encoder"]


class DeltaExtractor(nn.Module):
    """Computes Delta_t (B, channels, size, size) from float frames (B, 3, H, W) in [0, 1].

    - "rgb": o_t+1 - o_t (3 channels, in [-1, 1]);
    - "dino": F(o_t+1) - F(o_t) for the frozen feature encoder F (its channels and grid);
    - "flow": optical flow o_t -> o_t+1 in units of the image side (pixels / image_size).
    """

    def __init__(self, kind: str, config) -> None:
        super().__init__()
        self.kind, self.image_size = kind, config.image_size
        self.flow_estimator = None
        if kind == "rgb":
            self.channels, self.size = 3, config.image_size
        elif kind == "dino":
            self.features = build_feature_encoder(config)
            self.channels, self.size = self.features.channels, self.features.output_size
        elif kind == "flow":
            self.flow_estimator = FlowEstimator(config.flow_backend, config.raft_weights, config.raft_model)
            self.channels, self.size = 2, config.image_size
        else:
            raise ValueError(f"delta must be 'rgb', 'dino' or 'flow', got {kind!r}")

    @torch.no_grad()
    def forward(self, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None) -> torch.Tensor:
        if self.kind == "rgb":
            return next_obs - obs
        if self.kind == "dino":
            return self.features(next_obs) - self.features(obs)
        return flow_target(self.flow_estimator, obs, next_obs, flow)


def flow_target(estimator: FlowEstimator, obs: torch.Tensor, next_obs: torch.Tensor,
                flow: torch.Tensor | None = None) -> torch.Tensor:
    """Flow in units of the image side; ``flow`` (B, 2, H, W, pixels) skips the estimator
    (precomputed by a data loader)."""
    side = obs.shape[-1]
    if flow is None:
        flow = estimator(obs, next_obs)
    elif flow.shape != (obs.shape[0], 2, side, side):
        raise ValueError(f"precomputed flow must have shape {(obs.shape[0], 2, side, side)}, got {tuple(flow.shape)}")
    return flow.to(device=obs.device, dtype=torch.float32) / side
