"""Fixtures of the LAM wrapper tests; the fakes themselves are in fake_lam.py."""

from __future__ import annotations

import pytest

from fakes import FakeLAM, PatchEnv


@pytest.fixture
def fake_lam() -> FakeLAM:
    return FakeLAM()


@pytest.fixture
def make_patch_env():
    return PatchEnv
