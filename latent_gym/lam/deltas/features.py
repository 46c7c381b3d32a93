"""Frozen feature encoders behind the feature difference Delta DINO (CoMo, CFD-AE "dino")."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from latent_gym.lam.deltas.stand_ins import announce_stand_in
from latent_gym.lam.registries import FEATURE_ENCODERS


class RandomConvFeatures(nn.Module):
    """No-download stand-in for DINOv2: a frozen three-layer conv net with seeded He-normal
    random weights (stride 4, ReLU). Random conv features keep local structure (edges, colour
    blobs) that a feature difference can track. Weights live in buffers, so they are saved in
    the checkpoint and never trained."""

    def __init__(self, image_size: int, channels: int = 64, seed: int = 0) -> None:
        super().__init__()
        generator = torch.Generator().manual_seed(seed)
        hidden = max(16, channels // 2)
        shapes = [(hidden, 3, 3, 3), (channels, hidden, 3, 3), (channels, channels, 3, 3)]
        for index, shape in enumerate(shapes):
            fan_in = shape[1] * shape[2] * shape[3]
            self.register_buffer(f"weight{index}", torch.randn(shape, generator=generator) * math.sqrt(2.0 / fan_in))
        self.channels = channels
        self.output_size = image_size // 4

    @torch.no_grad()
    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = (images - 0.5) / 0.25
        x = F.relu(F.conv2d(x, self.weight0, stride=2, padding=1))
        x = F.relu(F.conv2d(x, self.weight1, stride=2, padding=1))
        return F.conv2d(x, self.weight2, padding=1)


@FEATURE_ENCODERS.register("dinov2", weights_in_checkpoint=False)
def dinov2_features(config) -> nn.Module:
    """Frozen DINOv2 from the local ``dinov2_weights`` (imported only when chosen)."""
    from latent_gym.lam.deltas.dinov2 import DinoV2Features

    return DinoV2Features(config.dinov2_weights, config.dinov2_model, config.dinov2_input_size)


@FEATURE_ENCODERS.register("random_conv")
def random_conv_features(config) -> nn.Module:
    """The random-conv stand-in, announced once per process (:func:`announce_stand_in`)."""
    announce_stand_in("random_conv")
    return RandomConvFeatures(config.image_size, config.feature_dim, config.seed)


def build_feature_encoder(config) -> nn.Module:
    """The frozen encoder a LAMConfig selects (``effective_feature_encoder``)."""
    return FEATURE_ENCODERS[config.effective_feature_encoder].target(config)
