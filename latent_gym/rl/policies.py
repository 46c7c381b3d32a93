"""An SB3 actor whose action head is a latent layer followed by a trainable copy of a decoder.

LAPO's Stage 3 offers two ways to use the decoder while RL fine-tunes the latent policy: keep it
frozen (the agent acts in the latent box through
:class:`~latent_gym.rl.vec_env.LatentActionVecEnv`) or train it online with the policy. This is
the second: the env is the physical one, and the actor's mean is
``decoder(latent_from_unit(W h + b))`` for the actor features ``h``, so PPO's gradient reaches the
latent layer, the MLP below it and the decoder's weights alike. The Gaussian's log std is over
the physical actions.
"""

from __future__ import annotations

import copy

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


class UnitLatentDecoder(nn.Module):
    """Unit-box latents (B, d_z) -> physical actions: a decoder's range mapping and its network.

    Latents are not clipped to the box (its gradient would vanish there); the decoder extrapolates.
    """

    def __init__(self, decoder: nn.Module):
        super().__init__()
        self.decoder = decoder

    def forward(self, unit: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.decoder.latent_from_unit(unit))


class DecodedActorPolicy(ActorCriticPolicy):
    """``MlpPolicy`` with ``action_net = Sequential(Linear(features, d_z), UnitLatentDecoder(copy of decoder))``.

    ``decoder`` (policy kwarg): a :class:`~latent_gym.decoders.LatentActionDecoder` that does not
    read frames; the policy trains its own copy.
    """

    def __init__(self, *args, decoder: nn.Module, **kwargs):
        if getattr(decoder, "condition_on_obs", False):
            raise ValueError("the online decoder reads no frames (state observations): fit one without --condition-on-obs")
        self._decoder_template = [decoder]  # a list: nn.Module takes no submodule before its __init__
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.latent_decoder = copy.deepcopy(self._decoder_template[0]).train()
        latent_layer = nn.Linear(self.mlp_extractor.latent_dim_pi, self.latent_decoder.latent_dim)
        self.action_net = nn.Sequential(latent_layer, UnitLatentDecoder(self.latent_decoder))
        for parameter in self.latent_decoder.parameters():
            parameter.requires_grad_(True)
        # The head changed after super() made the optimizer: make it again over every parameter.
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def latent_mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The unit-box latent the actor's mean passes through (what behaviour cloning fits)."""
        features = self.extract_features(obs, self.pi_features_extractor)
        return self.action_net[0](self.mlp_extractor.forward_actor(features))
