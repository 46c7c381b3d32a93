"""Tiny data for policy tests: fake-env videos (action-free) annotated by an untrained tiny LAM,
and a few labelled fake-env demos."""

import pytest

from fakes import record_fake_episodes, tiny_config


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
