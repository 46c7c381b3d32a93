"""Genie-style spatiotemporal transformer: patch tokens, attention within each frame (spatial)
and across frames at each patch position (temporal, causal)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from latent_gym.lam.backbones.conv import head_channels, head_prediction, init_prediction_head
from latent_gym.lam.registries import BACKBONES


class _Attention(nn.Module):
    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, causal: bool = False) -> torch.Tensor:
        batch, length, dim = x.shape
        q, k, v = self.qkv(x).view(batch, length, 3, self.num_heads, dim // self.num_heads).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, k, v, is_causal=causal)
        return self.proj(out.transpose(1, 2).reshape(batch, length, dim))


class STBlock(nn.Module):
    """Spatial attention, then causal temporal attention (only built for multi-frame inputs, so
    no parameter goes unused under DDP), then an MLP."""

    def __init__(self, dim: int, num_heads: int, temporal: bool = True) -> None:
        super().__init__()
        self.spatial_norm, self.spatial = nn.LayerNorm(dim), _Attention(dim, num_heads)
        self.temporal_norm = nn.LayerNorm(dim) if temporal else None
        self.temporal = _Attention(dim, num_heads) if temporal else None
        self.mlp_norm = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.GELU(), nn.Linear(4 * dim, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, frames, patches, dim = x.shape
        flat = x.reshape(batch * frames, patches, dim)
        flat = flat + self.spatial(self.spatial_norm(flat))
        x = flat.view(batch, frames, patches, dim)
        if frames > 1:
            if self.temporal is None:
                raise ValueError(f"this block was built for one frame, got {frames}")
            per_patch = x.transpose(1, 2).reshape(batch * patches, frames, dim)
            per_patch = per_patch + self.temporal(self.temporal_norm(per_patch), causal=True)
            x = per_patch.view(batch, patches, frames, dim).transpose(1, 2)
        return x + self.mlp(self.mlp_norm(x))


class SpatioTemporalEncoder(nn.Module):
    """Frames with their own channel counts (e.g. [3, 3] for (o_t, o_t+1), [3, C] for
    (o_t, Delta_t), [C] for Delta_t) -> tokens (B, T, N, D) -> pooled last frame -> ``out_dim``."""

    def __init__(
        self,
        frame_channels: list[int],
        out_dim: int,
        image_size: int,
        patch_size: int = 8,
        width: int = 256,
        depth: int = 8,
        num_heads: int = 4,
    ) -> None:
        super().__init__()
        self.frame_channels = list(frame_channels)
        self.embed = nn.ModuleList(nn.Conv2d(c, width, patch_size, stride=patch_size) for c in frame_channels)
        patches = (image_size // patch_size) ** 2
        self.spatial_position = nn.Parameter(torch.randn(1, 1, patches, width) * 0.02)
        self.temporal_position = nn.Parameter(torch.randn(1, len(frame_channels), 1, width) * 0.02)
        temporal = len(frame_channels) > 1
        self.blocks = nn.ModuleList(STBlock(width, num_heads, temporal) for _ in range(depth))
        self.norm = nn.LayerNorm(width)
        self.head = nn.Linear(width, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: the frames stacked on channels (B, sum(frame_channels), H, W)."""
        frames = x.split(self.frame_channels, dim=1)
        tokens = torch.stack([embed(frame).flatten(2).transpose(1, 2) for embed, frame in zip(self.embed, frames)], 1)
        tokens = tokens + self.spatial_position + self.temporal_position
        for block in self.blocks:
            tokens = block(tokens)
        return self.head(self.norm(tokens[:, -1]).mean(dim=1))


class SpatioTemporalFDM(nn.Module):
    """Patch tokens of o_t, each block's input shifted by a projection of z (additive
    conditioning); a linear head predicts each patch's content and copy-gate logits, blended
    with o_t as in the conv FDM (``head="gated"``), or its content alone (``head="plain"``)."""

    def __init__(
        self,
        latent_dim: int,
        image_size: int,
        patch_size: int = 8,
        width: int = 256,
        depth: int = 8,
        num_heads: int = 4,
        head: str = "gated",
    ) -> None:
        super().__init__()
        self.fdm_head = head
        self.patch_size, self.grid = patch_size, image_size // patch_size
        self.embed = nn.Conv2d(3, width, patch_size, stride=patch_size)
        self.position = nn.Parameter(torch.randn(1, 1, self.grid**2, width) * 0.02)
        self.condition = nn.ModuleList(nn.Linear(latent_dim, width) for _ in range(depth))
        self.blocks = nn.ModuleList(STBlock(width, num_heads, temporal=False) for _ in range(depth))
        self.norm = nn.LayerNorm(width)
        # Output features are ordered (pixel, channel), so in a gated head every 4th bias is a gate bias.
        self.head = nn.Linear(width, patch_size**2 * head_channels(head))
        init_prediction_head(self.head, head)

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        tokens = self.embed(obs * 2 - 1).flatten(2).transpose(1, 2).unsqueeze(1) + self.position
        for condition, block in zip(self.condition, self.blocks):
            tokens = block(tokens + condition(z)[:, None, None, :])
        patches = self.head(self.norm(tokens[:, 0]))  # (B, N, p p 4)
        batch, p, g, c = obs.shape[0], self.patch_size, self.grid, head_channels(self.fdm_head)
        logits = patches.view(batch, g, g, p, p, c).permute(0, 5, 1, 3, 2, 4).reshape(batch, c, g * p, g * p)
        return head_prediction(obs, logits, self.fdm_head)


@BACKBONES.register("st_transformer", default_width=256, default_depth=8)
class SpatioTemporalBackbone:
    """Genie-style spatiotemporal transformer: ``width``-dim tokens, ``depth`` blocks."""

    @staticmethod
    def encoder(config, frame_channels: list[int], out_dim: int) -> nn.Module:
        return SpatioTemporalEncoder(
            frame_channels,
            out_dim,
            config.image_size,
            config.patch_size,
            config.effective_width,
            config.effective_depth,
            config.num_heads,
        )

    @staticmethod
    def fdm(config) -> nn.Module:
        return SpatioTemporalFDM(
            config.latent_dim,
            config.image_size,
            config.patch_size,
            config.effective_width,
            config.effective_depth,
            config.num_heads,
            config.fdm_head,
        )

    @staticmethod
    def check(config) -> None:
        if config.image_size % config.patch_size:
            raise ValueError(f"image_size={config.image_size!r} is not a multiple of patch_size={config.patch_size!r}")
        if config.effective_width % config.num_heads:
            raise ValueError(f"width={config.effective_width!r} is not divisible by num_heads={config.num_heads!r}")
