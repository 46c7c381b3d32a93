"""Network bodies of the latent action models: a small CNN and a spatiotemporal transformer.

Both provide the same three roles, so paradigms are written once:
- an encoder of stacked inputs (IDM over (o_t, o_t+1), CoMo's (o_t, Delta_t), CFD-AE's Delta_t)
  that returns a flat vector,
- a forward dynamics model FDM(o_t, z) -> predicted o_t+1,
- a decoder from z alone to a map (LAOF's flow decoder, CFD-AE's Delta decoder; CNN in both).

Each registers itself in :data:`latent_gym.lam.registries.BACKBONES`.
"""

from latent_gym.lam.backbones.conv import ConvBackbone, ConvEncoder, ConvFDM, LatentToMapDecoder
from latent_gym.lam.backbones.st_transformer import SpatioTemporalBackbone, SpatioTemporalEncoder, SpatioTemporalFDM

__all__ = [
    "ConvBackbone",
    "ConvEncoder",
    "ConvFDM",
    "LatentToMapDecoder",
    "SpatioTemporalBackbone",
    "SpatioTemporalEncoder",
    "SpatioTemporalFDM",
]
