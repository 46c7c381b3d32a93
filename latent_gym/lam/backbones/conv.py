"""Small convolutional IDM/encoder, FiLM-conditioned U-Net FDM and latent-to-map decoder."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from latent_gym.lam.registries import BACKBONES


def _channels(width: int, stage: int) -> int:
    # Channels double per stage up to 4x the base width (keeps the model near 1 M parameters).
    return width * min(2**stage, 4)


def _norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(8, channels), channels)


PREDICTION_CHANNELS = 4
"""Gated FDM heads output RGB content logits plus one copy-gate logit per pixel."""
_GATE_BIAS = -3.0  # sigmoid(-3) ~ 0.05: an untrained FDM nearly copies o_t


def head_channels(head: str = "gated") -> int:
    """Output channels per pixel of an FDM head: content and gate (gated) or content only (plain)."""
    return PREDICTION_CHANNELS if head == "gated" else 3


def init_prediction_head(head: nn.Module, fdm_head: str = "gated") -> None:
    """Zero weights; a gated head's gate bias starts nearly closed (see ``blend_prediction``), a
    plain head starts at mid-grey."""
    nn.init.zeros_(head.weight)
    with torch.no_grad():
        head.bias.zero_()
        if fdm_head == "gated":
            head.bias[PREDICTION_CHANNELS - 1 :: PREDICTION_CHANNELS] = _GATE_BIAS


def blend_prediction(obs: torch.Tensor, head_output: torch.Tensor) -> torch.Tensor:
    """o_hat = o_t + alpha * (c - o_t), with content c = sigmoid(.) and gate alpha = sigmoid(.).

    The per-pixel gate lets the FDM leave static pixels exactly as they are and repaint only
    where things move; a plain residual head spreads small errors over the whole frame, which
    costs SSIM. The prediction is a convex blend, so it stays in [0, 1]."""
    content = torch.sigmoid(head_output[:, :3])
    gate = torch.sigmoid(head_output[:, 3:4])
    return obs + gate * (content - obs)


def head_prediction(obs: torch.Tensor, head_output: torch.Tensor, fdm_head: str = "gated") -> torch.Tensor:
    """The predicted frame in [0, 1] from a head's per-pixel output: ``blend_prediction`` (gated)
    or sigmoid(content) (plain)."""
    if fdm_head == "gated":
        return blend_prediction(obs, head_output)
    return torch.sigmoid(head_output)


class ConvEncoder(nn.Module):
    """Stride-2 conv stages over the channel-stacked inputs, then a linear head to ``out_dim``."""

    def __init__(self, in_channels: int, out_dim: int, image_size: int, width: int = 32, depth: int = 4) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = in_channels
        for stage in range(depth):
            out = _channels(width, stage)
            layers += [nn.Conv2d(channels, out, 4, stride=2, padding=1), _norm(out), nn.SiLU()]
            channels = out
        self.body = nn.Sequential(*layers)
        side = image_size // 2**depth
        self.head = nn.Linear(channels * side * side, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x).flatten(1))


class FiLM(nn.Module):
    """Feature-wise affine modulation x * (1 + gamma(z)) + beta(z)."""

    def __init__(self, latent_dim: int, channels: int) -> None:
        super().__init__()
        self.to_scale_shift = nn.Linear(latent_dim, 2 * channels)

    def forward(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        scale, shift = self.to_scale_shift(z)[:, :, None, None].chunk(2, dim=1)
        return x * (1 + scale) + shift


class _UpStage(nn.Module):
    """Conv at the coarse level (cheap), nearest upsample, add the encoder skip, FiLM(z), refine."""

    def __init__(self, in_channels: int, out_channels: int, latent_dim: int) -> None:
        super().__init__()
        self.reduce = nn.Conv2d(in_channels, out_channels, 3, padding=1)
        self.norm = _norm(out_channels)
        self.film = FiLM(latent_dim, out_channels)
        self.refine = nn.Sequential(nn.Conv2d(out_channels, out_channels, 3, padding=1), _norm(out_channels), nn.SiLU())

    def forward(self, x, skip, z):
        x = F.interpolate(self.reduce(x), size=skip.shape[-2:], mode="nearest") + skip
        return self.refine(F.silu(self.film(self.norm(x), z)))


class ConvFDM(nn.Module):
    """U-Net over o_t whose bottleneck and decoder stages are FiLM-modulated by z; a gated head
    repaints moving pixels (``blend_prediction``), a plain one predicts the frame
    (``head_prediction``). Full-resolution work is one output conv over (bilinearly upsampled
    features, o_t), which keeps it CPU-cheap."""

    def __init__(self, latent_dim: int, image_size: int, width: int = 32, depth: int = 4, head: str = "gated") -> None:
        super().__init__()
        self.fdm_head = head
        self.down = nn.ModuleList()
        channels = [3]
        for stage in range(depth):
            out = _channels(width, stage)
            self.down.append(nn.Sequential(nn.Conv2d(channels[-1], out, 4, stride=2, padding=1), _norm(out), nn.SiLU()))
            channels.append(out)
        self.bottleneck_film = FiLM(latent_dim, channels[-1])
        self.up = nn.ModuleList(_UpStage(channels[i + 1], channels[i], latent_dim) for i in reversed(range(1, depth)))
        self.out = nn.Conv2d(channels[1] + 3, head_channels(head), 3, padding=1)
        init_prediction_head(self.out, head)

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        skips = [obs * 2 - 1]
        for stage in self.down:
            skips.append(stage(skips[-1]))
        x = F.silu(self.bottleneck_film(skips.pop(), z))
        for stage in self.up:
            x = stage(x, skips.pop(), z)
        x = F.interpolate(x, size=obs.shape[-2:], mode="bilinear", align_corners=False)
        return head_prediction(obs, self.out(torch.cat([x, obs], dim=1)), self.fdm_head)


class LatentToMapDecoder(nn.Module):
    """z -> (out_channels, out_size, out_size): a linear seed map upsampled by conv stages."""

    def __init__(self, latent_dim: int, out_channels: int, out_size: int, width: int = 32, depth: int = 4) -> None:
        super().__init__()
        stages = max(0, min(depth, (out_size // 4).bit_length() - 1))
        self.seed_side = max(1, out_size // 2**stages)
        top = _channels(width, stages)
        self.seed = nn.Linear(latent_dim, top * self.seed_side**2)
        self.top_channels, self.out_size = top, out_size
        layers: list[nn.Module] = []
        channels = top
        for stage in reversed(range(stages)):
            out = _channels(width, stage)
            # Convolve at the coarse level, then upsample: 4x cheaper than the other way round.
            layers += [nn.Conv2d(channels, out, 3, padding=1), _norm(out), nn.SiLU(), nn.Upsample(scale_factor=2, mode="nearest")]
            channels = out
        self.body = nn.Sequential(*layers)
        self.out = nn.Conv2d(channels, out_channels, 3, padding=1)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        x = self.seed(z).view(z.shape[0], self.top_channels, self.seed_side, self.seed_side)
        x = self.out(self.body(F.silu(x)))
        if x.shape[-1] != self.out_size:
            x = F.interpolate(x, size=(self.out_size, self.out_size), mode="bilinear", align_corners=False)
        return x


# oneDNN runs these small convolutions 1.2-1.5x faster on channels-last weights (CPU inference
# and training), and uint8 HxWx3 frames are channels-last already.
@BACKBONES.register("conv", default_width=32, default_depth=4, channels_last=True)
class ConvBackbone:
    """Small CNN IDM + FiLM-conditioned U-Net FDM; ``width`` channels, ``depth`` stride-2 stages."""

    @staticmethod
    def encoder(config, frame_channels: list[int], out_dim: int) -> nn.Module:
        return ConvEncoder(sum(frame_channels), out_dim, config.image_size, config.effective_width, config.effective_depth)

    @staticmethod
    def fdm(config) -> nn.Module:
        return ConvFDM(config.latent_dim, config.image_size, config.effective_width, config.effective_depth, config.fdm_head)

    @staticmethod
    def check(config) -> None:
        if 2**config.effective_depth > config.image_size:
            raise ValueError(f"depth={config.effective_depth!r} halves image_size={config.image_size!r} below one pixel")
