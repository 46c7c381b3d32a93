"""Policy and stage configs small enough to train a policy in well under a second."""

from __future__ import annotations


def tiny_policy(**overrides):
    from latent_gym.policies import PolicyConfig

    settings = dict(image_size=16, width=4, feature_dim=16, head_hidden=(16,), text_dim=8, chunk_size=3)
    settings.update(overrides)
    return PolicyConfig(**settings)


def tiny_stage(**overrides):
    from latent_gym.policies import StageConfig

    settings = dict(
        steps=20, batch_size=8, warmup_steps=0, backbone_lr=1e-3, head_lr=3e-3, log_every=5, save_every=1000, show_progress=False
    )
    settings.update(overrides)
    return StageConfig(**settings)
