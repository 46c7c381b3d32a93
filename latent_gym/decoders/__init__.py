"""Latent-to-action decoders, fitted on IDM latents of true frame pairs.

Not the paper's LAP head, which maps the latent action a policy backbone predicts and is
trained end to end in Stage III; a decoder is fitted on its own, after the LAM.

A decoder maps a latent action z (optionally with the current frame o_t) to the physical
action a_t. :class:`~latent_gym.wrappers.LatentActionSpace` uses one to let agents act in a
LAM's latent space; ``latent-gym fit-decoder`` fits one from a dataset. A
:class:`~latent_gym.decoders.LatentBasis` (:func:`fit_latent_basis`) is a smaller box fitted to
the annotated latents that an agent may act in instead of the decoder's unit box.
"""

from latent_gym.decoders.basis import LatentBasis, LatentBasisConfig, fit_latent_basis, load_latent_basis
from latent_gym.decoders.checkpoint import format_decoder_fit, load_decoder, read_decoder_info, save_decoder
from latent_gym.decoders.config import DecoderConfig, FitConfig
from latent_gym.decoders.fitting import (
    LatentActionPairs,
    action_errors,
    encode_episode_pairs,
    fit_decoder,
    fit_decoder_on_dataset,
    split_by_episode,
)
from latent_gym.decoders.heads import HEADS
from latent_gym.decoders.modeling import LatentActionDecoder
from latent_gym.decoders.protocol import Decoder

__all__ = [
    "HEADS",
    "Decoder",
    "DecoderConfig",
    "FitConfig",
    "LatentActionDecoder",
    "LatentActionPairs",
    "LatentBasis",
    "LatentBasisConfig",
    "action_errors",
    "encode_episode_pairs",
    "fit_decoder",
    "fit_decoder_on_dataset",
    "fit_latent_basis",
    "format_decoder_fit",
    "load_decoder",
    "load_latent_basis",
    "read_decoder_info",
    "save_decoder",
    "split_by_episode",
]
