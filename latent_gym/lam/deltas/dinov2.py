"""Frozen DINOv2 ViT loaded from local weights (no download).

Two sources: a DINOv2 state-dict file (.pth/.pt/.safetensors, the official
``dinov2_vit*14_pretrain.pth`` layout) read into the compact ViT below, or a local clone of the
facebookresearch/dinov2 repository (a directory with hubconf.py) built through torch.hub with
``pretrained=False`` and then loaded from ``<dir>/<model>_pretrain.pth``.
"""

from __future__ import annotations

import re
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

PATCH = 14
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


class _Block(nn.Module):
    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.norm1, self.norm2 = nn.LayerNorm(dim, eps=1e-6), nn.LayerNorm(dim, eps=1e-6)
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        self.fc1, self.fc2 = nn.Linear(dim, 4 * dim), nn.Linear(4 * dim, dim)
        self.ls1, self.ls2 = nn.Parameter(torch.ones(dim)), nn.Parameter(torch.ones(dim))

    def forward(self, x):
        batch, length, dim = x.shape
        q, k, v = self.qkv(self.norm1(x)).view(batch, length, 3, self.num_heads, -1).permute(2, 0, 3, 1, 4)
        attended = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(batch, length, dim)
        x = x + self.ls1 * self.proj(attended)
        return x + self.ls2 * self.fc2(F.gelu(self.fc1(self.norm2(x))))


class DinoV2ViT(nn.Module):
    """The DINOv2 ViT-S/B/L forward pass (MLP blocks, LayerScale, optional register tokens)."""

    def __init__(self, dim: int, depth: int, num_position_tokens: int, num_registers: int = 0) -> None:
        super().__init__()
        self.dim, self.num_registers = dim, num_registers
        self.patch_embed = nn.Conv2d(3, dim, PATCH, stride=PATCH)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, num_position_tokens, dim))
        self.register_tokens = nn.Parameter(torch.zeros(1, num_registers, dim)) if num_registers else None
        self.blocks = nn.ModuleList(_Block(dim, max(1, dim // 64)) for _ in range(depth))
        self.norm = nn.LayerNorm(dim, eps=1e-6)

    def _positions(self, grid: int) -> torch.Tensor:
        cls_position, patch_position = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        source = int(round(patch_position.shape[1] ** 0.5))
        if source != grid:
            patch_position = patch_position.reshape(1, source, source, self.dim).permute(0, 3, 1, 2)
            patch_position = F.interpolate(patch_position, size=(grid, grid), mode="bicubic", align_corners=False)
            patch_position = patch_position.permute(0, 2, 3, 1).reshape(1, grid * grid, self.dim)
        return torch.cat([cls_position, patch_position], dim=1)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """ImageNet-normalized images (B, 3, 14g, 14g) -> normalized patch tokens (B, dim, g, g)."""
        grid = images.shape[-1] // PATCH
        tokens = self.patch_embed(images).flatten(2).transpose(1, 2)
        tokens = torch.cat([self.cls_token.expand(len(tokens), -1, -1), tokens], dim=1) + self._positions(grid)
        if self.register_tokens is not None:
            tokens = torch.cat([tokens[:, :1], self.register_tokens.expand(len(tokens), -1, -1), tokens[:, 1:]], 1)
        for block in self.blocks:
            tokens = block(tokens)
        patches = self.norm(tokens)[:, 1 + self.num_registers :]
        return patches.transpose(1, 2).reshape(len(images), self.dim, grid, grid)


# official key -> key of the compact ViT above
_RENAMES = (
    ("attn.qkv.", "qkv."),
    ("attn.proj.", "proj."),
    ("mlp.fc1.", "fc1."),
    ("mlp.fc2.", "fc2."),
    ("ls1.gamma", "ls1"),
    ("ls2.gamma", "ls2"),
    ("patch_embed.proj.", "patch_embed."),
)


def load_dinov2_state_dict_file(path: Path) -> DinoV2ViT:
    """Build a DinoV2ViT whose sizes are read off the state dict, and load it strictly."""
    try:
        if path.suffix == ".safetensors":
            from safetensors.torch import load_file

            state = load_file(str(path))
        else:
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        raise ValueError(f"cannot read DINOv2 weights {path}: {error}") from error
    for wrapper in ("model", "state_dict", "teacher"):
        if isinstance(state, dict) and wrapper in state and isinstance(state[wrapper], dict):
            state = state[wrapper]
    if not isinstance(state, dict) or "pos_embed" not in state or "patch_embed.proj.weight" not in state:
        raise ValueError(f"{path} is not a DINOv2 ViT state dict (no pos_embed / patch_embed.proj.weight keys)")
    renamed = {}
    for key, value in state.items():
        key = re.sub(r"^(module\.|backbone\.)", "", key)
        key = re.sub(r"^blocks\.\d+\.(\d+)\.", r"blocks.\1.", key) if re.match(r"^blocks\.\d+\.\d+\.", key) else key
        for old, new in _RENAMES:
            key = key.replace(old, new)
        if key == "mask_token":
            continue  # used only for masked pre-training
        renamed[key] = value
    if any(".w12." in key for key in renamed):
        raise ValueError(f"{path}: SwiGLU blocks (ViT-g) are not supported; use a ViT-S/B/L checkpoint")
    depth = 1 + max(int(m.group(1)) for m in (re.match(r"blocks\.(\d+)\.", k) for k in renamed) if m)
    dim = renamed["pos_embed"].shape[-1]
    registers = renamed["register_tokens"].shape[1] if "register_tokens" in renamed else 0
    model = DinoV2ViT(dim, depth, renamed["pos_embed"].shape[1], registers)
    missing, unexpected = model.load_state_dict(renamed, strict=False)
    if missing or unexpected:
        raise ValueError(f"{path}: DINOv2 weights do not fit the ViT (missing {missing[:5]}, unexpected {unexpected[:5]})")
    return model


class DinoV2Features(nn.Module):
    """Frozen DINOv2 patch features of frames resized to ``input_size`` (a multiple of 14)."""

    def __init__(self, weights: str, model_name: str = "dinov2_vits14", input_size: int = 224) -> None:
        super().__init__()
        if not weights:
            raise ValueError(
                "DINOv2 features need a local weights path (state-dict file or torch.hub repo "
                "directory); nothing is downloaded. Use feature_encoder='random_conv' to run without."
            )
        path = Path(weights)
        if not path.exists():
            raise FileNotFoundError(f"DINOv2 weights not found: {path}")
        self.input_size, self.output_size = input_size, input_size // PATCH
        self.register_buffer("mean", torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        if path.is_dir():
            self.vit, self._hub = _load_from_hub_dir(path, model_name), True
            self.channels = self.vit.embed_dim
        else:
            self.vit, self._hub = load_dinov2_state_dict_file(path), False
            self.channels = self.vit.dim
        self.vit.eval().requires_grad_(False)

    def train(self, mode: bool = True):
        super().train(mode)
        self.vit.eval()  # frozen: never switch to training behaviour
        return self

    @torch.no_grad()
    def forward(self, images: torch.Tensor) -> torch.Tensor:
        resized = F.interpolate(images, size=(self.input_size,) * 2, mode="bilinear", align_corners=False)
        normalized = (resized - self.mean) / self.std
        if not self._hub:
            return self.vit(normalized)
        patches = self.vit.forward_features(normalized)["x_norm_patchtokens"]
        return patches.transpose(1, 2).reshape(len(images), self.channels, self.output_size, self.output_size)


def _load_from_hub_dir(directory: Path, model_name: str) -> nn.Module:
    if not (directory / "hubconf.py").is_file():
        raise ValueError(
            f"{directory} is a directory but has no hubconf.py (expected a local clone of "
            "facebookresearch/dinov2); or pass a state-dict file instead"
        )
    weights = directory / f"{model_name}_pretrain.pth"
    if not weights.is_file():
        raise FileNotFoundError(
            f"torch.hub repo {directory} has no weights file {weights.name}; put the "
            "official checkpoint there, or pass the weights file itself"
        )
    model = torch.hub.load(str(directory), model_name, source="local", pretrained=False)
    model.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
    return model
