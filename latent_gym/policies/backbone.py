"""The policy backbone h_t = Backbone(o_t, l): a vision encoder of the front view conditioned on
the task instruction by FiLM (per-channel scales and shifts from a learned text embedding).

It stands in for the paper's VLM at a size that trains on a CPU: ``resnet`` is a small residual
conv net with FiLM after every stage; ``vit`` a small vision transformer (random init, no
downloaded weights) with FiLM on its pooled features.
"""

from __future__ import annotations

import re

import torch
from torch import nn

from latent_gym.policies.config import PolicyConfig

PAD, UNKNOWN = 0, 1
_WORD = re.compile(r"[a-z0-9]+")


def words(instruction: str) -> list[str]:
    """Lower-case alphanumeric words of an instruction."""
    return _WORD.findall(instruction.lower())


def vocabulary_of(instructions) -> tuple[str, ...]:
    """Sorted distinct words of some instructions."""
    return tuple(sorted({word for text in instructions for word in words(text)}))


class InstructionEmbedding(nn.Module):
    """Mean of learned word embeddings; words outside the vocabulary share one token."""

    def __init__(self, vocabulary: tuple[str, ...], dim: int):
        super().__init__()
        self.index = {word: i + 2 for i, word in enumerate(vocabulary)}
        self.embedding = nn.Embedding(len(vocabulary) + 2, dim, padding_idx=PAD)

    def tokenize(self, instructions: list[str]) -> torch.Tensor:
        """(B, L) word ids, padded with PAD; an empty instruction is one unknown-word token."""
        ids = [[self.index.get(word, UNKNOWN) for word in words(text)] or [UNKNOWN] for text in instructions]
        length = max(len(row) for row in ids)
        return torch.tensor([row + [PAD] * (length - len(row)) for row in ids], dtype=torch.long)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        mask = (tokens != PAD).unsqueeze(-1).float()
        return (self.embedding(tokens) * mask).sum(1) / mask.sum(1).clamp_min(1.0)


class FiLM(nn.Module):
    """x * (1 + gamma(e)) + beta(e), per channel; starts as the identity."""

    def __init__(self, text_dim: int, channels: int):
        super().__init__()
        self.project = nn.Linear(text_dim, 2 * channels)
        nn.init.zeros_(self.project.weight)
        nn.init.zeros_(self.project.bias)

    def forward(self, x: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.project(text).chunk(2, dim=-1)
        shape = (x.shape[0], -1) + (1,) * (x.dim() - 2)
        return x * (1 + gamma.view(shape)) + beta.view(shape)


class ResidualBlock(nn.Module):
    """Two 3x3 convs with GroupNorm and a (strided, projected where needed) skip."""

    def __init__(self, in_channels: int, out_channels: int, stride: int):
        super().__init__()
        groups = min(8, out_channels)
        self.body = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, 3, stride=stride, padding=1, bias=False),
            nn.GroupNorm(groups, out_channels), nn.ReLU(inplace=True),
            nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False),
            nn.GroupNorm(groups, out_channels),
        )  # fmt: skip
        self.skip = (
            nn.Identity() if stride == 1 and in_channels == out_channels
            else nn.Sequential(nn.Conv2d(in_channels, out_channels, 1, stride=stride, bias=False), nn.GroupNorm(groups, out_channels))
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.skip(x))


class ResNetEncoder(nn.Module):
    """Stem (stride 2) and three residual stages (channels w, 2w, 4w, each stride 2), FiLM after
    each, pooled to 4x4: a 64 px frame becomes a 4x4 map without pooling."""

    def __init__(self, width: int, text_dim: int, out_dim: int):
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(3, width, 3, stride=2, padding=1, bias=False), nn.GroupNorm(min(8, width), width), nn.ReLU()
        )
        channels = [width, 2 * width, 4 * width]
        self.stages = nn.ModuleList(ResidualBlock(channels[max(i - 1, 0)], channels[i], stride=2) for i in range(len(channels)))
        self.films = nn.ModuleList(FiLM(text_dim, c) for c in channels)
        self.pool = nn.AdaptiveAvgPool2d(4)
        self.out_dim = channels[-1] * 16

    def forward(self, images: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        x = self.stem(images)
        for stage, film in zip(self.stages, self.films):
            x = film(stage(x), text)
        return self.pool(x).flatten(1)


class ViTEncoder(nn.Module):
    """A small vision transformer: 8x8 patches, learned position embeddings, pre-norm encoder
    layers (torch's ``nn.TransformerEncoder``), mean-pooled tokens, FiLM on the pooled features.

    Built from torch alone: timm's VisionTransformer would fit, but timm needs torchvision, whose
    install replaces a CPU torch build with a CUDA one."""

    def __init__(self, width: int, text_dim: int, image_size: int, depth: int = 6, heads: int = 3, patch: int = 8):
        super().__init__()
        if image_size % patch:
            raise ValueError(f"backbone='vit' needs image_size divisible by {patch}, got {image_size}")
        embed_dim = 6 * width
        self.patches = nn.Conv2d(3, embed_dim, patch, stride=patch)
        self.position = nn.Parameter(torch.zeros(1, (image_size // patch) ** 2, embed_dim))
        nn.init.trunc_normal_(self.position, std=0.02)
        layer = nn.TransformerEncoderLayer(
            embed_dim, heads, 4 * embed_dim, dropout=0.0, activation="gelu", batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(embed_dim)
        self.film = FiLM(text_dim, embed_dim)
        self.out_dim = embed_dim

    def forward(self, images: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        tokens = self.patches(images).flatten(2).transpose(1, 2) + self.position
        return self.film(self.norm(self.encoder(tokens)).mean(1), text)


class Backbone(nn.Module):
    """h_t from frames (B, 3, S, S) in [0, 1], instruction tokens (B, L) and optional state (B, d_s)."""

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.text = InstructionEmbedding(vocabulary_of(config.instructions), config.text_dim)
        if config.backbone == "resnet":
            self.encoder = ResNetEncoder(config.width, config.text_dim, config.feature_dim)
        else:
            self.encoder = ViTEncoder(config.width, config.text_dim, config.image_size)
        self.project = nn.Sequential(nn.Linear(self.encoder.out_dim + config.proprio_dim, config.feature_dim), nn.GELU())
        self.proprio_dim = config.proprio_dim

    def forward(self, images: torch.Tensor, tokens: torch.Tensor, state: torch.Tensor | None = None) -> torch.Tensor:
        features = self.encoder(images * 2.0 - 1.0, self.text(tokens))
        if self.proprio_dim:
            if state is None:
                raise ValueError(f"this policy reads proprioception (proprio_dim={self.proprio_dim}): pass the state")
            features = torch.cat([features, state], dim=-1)
        return self.project(features)
