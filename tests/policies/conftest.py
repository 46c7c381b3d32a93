"""Tiny data for policy tests: fake-env videos (action-free) annotated by an untrained tiny LAM,
and a few labelled fake-env demos."""

import pytest

from fakes import record_fake_episodes, tiny_config
from latent_gym.policies import PolicyConfig, StageConfig


def tiny_policy(**overrides) -> PolicyConfig:
    settings = dict(image_size=16, width=4, feature_dim=16, head_hidden=(16,), text_dim=8, chunk_size=3)
    settings.update(overrides)
    return PolicyConfig(**settings)


def tiny_stage(**overrides) -> StageConfig:
    settings = dict(
        steps=20, batch_size=8, warmup_steps=0, backbone_lr=1e-3, head_lr=3e-3, log_every=5, save_every=1000, show_progress=False
    )
    settings.update(overrides)
    return StageConfig(**settings)


@pytest.fixture(scope="session")
def lam_dir(tmp_path_factory):
    from latent_gym.lam import build, save

    return save(build(tiny_config()), tmp_path_factory.mktemp("lam") / "lam")


@pytest.fixture(scope="session")
def raw_videos(tmp_path_factory):
    return record_fake_episodes(tmp_path_factory.mktemp("videos") / "rec", range(6), strip_actions=True, image_size=16)


@pytest.fixture(scope="session")
def demos(tmp_path_factory):
    return record_fake_episodes(tmp_path_factory.mktemp("demos") / "rec", range(100, 104), image_size=16)


@pytest.fixture(scope="session")
def videos(tmp_path_factory, lam_dir, raw_videos):
    from latent_gym.data import AnnotateConfig, annotate

    out = tmp_path_factory.mktemp("annotated") / "ann"
    annotate(AnnotateConfig(lam=str(lam_dir), data=str(raw_videos), out=str(out), show_progress=False))
    return out
