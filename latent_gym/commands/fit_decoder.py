"""``latent-gym fit-decoder``: fit a latent-to-physical action decoder on a dataset's IDM latents.

Every (o_t, o_t+1) pair of the dataset is encoded with the LAM's IDM; a linear or MLP decoder
(optionally reading o_t) learns a_t from z_t on the training episodes, and its physical-action
MSE on held-out episodes is printed and stored in the decoder's JSON.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from latent_gym.config_checks import check_int
from latent_gym.decoders.config import DecoderConfig, FitConfig
from latent_gym.decoders.heads import HEADS


@dataclass(frozen=True)
class Config:
    """Fit a latent-to-physical action decoder on the IDM latents of a recording."""

    lam: str
    """LAM checkpoint directory (``latent-gym train-lam --out``)."""
    data: str
    """Recording (``latent-gym collect --out``)."""
    out: str
    """Decoder checkpoint directory (config.json + model.safetensors)."""
    kind: str = DecoderConfig.kind
    """Decoder head registered in ``latent_gym.decoders.heads.HEADS``: "linear" or "mlp"."""
    hidden_sizes: tuple[int, ...] = DecoderConfig.hidden_sizes
    """Widths of the MLP's hidden layers, e.g. ``--hidden-sizes 256 256``."""
    condition_on_obs: bool = DecoderConfig.condition_on_obs
    """Also read o_t through a small conv encoder."""
    obs_image_size: int = DecoderConfig.obs_image_size
    """Side o_t is resized to for the conv encoder."""
    fit: Annotated[FitConfig, tyro.conf.OmitArgPrefixes] = FitConfig()
    """How the decoder is fitted: steps, learning rate, batches, split."""
    encode_batch_size: int = 256
    """Frame pairs per ``lam.encode`` call."""
    num_threads: int = 0
    """torch threads (0 keeps torch's default; 1 is often fastest on a busy shared CPU)."""
    env: str | None = None
    """Gymnasium id whose action size the decoder must match (checked before fitting)."""
    progress: bool = True
    """Show progress bars."""

    def __post_init__(self) -> None:
        HEADS.check(self.kind)
        check_int("encode_batch_size", self.encode_batch_size)
        check_int("num_threads", self.num_threads, minimum=0)


def run(config: Config) -> int:
    from latent_gym.atomic_files import check_writable
    from latent_gym.decoders.checkpoint import format_decoder_fit, save_decoder
    from latent_gym.decoders.fitting import fit_decoder_on_dataset
    from latent_gym.envs.registration import env_action_shape

    for flag, path in (("--lam", config.lam), ("--data", config.data)):
        if not Path(path).exists():
            raise FileNotFoundError(f"{flag} {path!r} does not exist")
    check_writable(Path(config.out) / "config.json", "--out")
    if config.num_threads > 0:
        import torch

        torch.set_num_threads(config.num_threads)
    decoder, report = fit_decoder_on_dataset(
        config.lam, config.data, kind=config.kind, hidden_sizes=config.hidden_sizes,
        condition_on_obs=config.condition_on_obs, obs_image_size=config.obs_image_size, fit=config.fit,
        encode_batch_size=config.encode_batch_size, progress=config.progress,
        env_action_shape=env_action_shape(config.env) if config.env else None,
    )  # fmt: skip
    print(format_decoder_fit(decoder, save_decoder(decoder, config.out, report)))
    return 0
