"""Fixtures of the decoder tests: patch-env episodes (FakeLAM encodes the motion)."""

from __future__ import annotations

import pytest

from fakes import FakeLAM, patch_episodes


@pytest.fixture(scope="session")
def episodes() -> list[dict]:
    return patch_episodes(20)


@pytest.fixture
def fake_lam() -> FakeLAM:
    return FakeLAM(image_size=16)
