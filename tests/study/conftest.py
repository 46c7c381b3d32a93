"""Fixtures of the study tests: the micro spec (``fakes.study``) run once per module."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.study import micro_spec, quiet


@pytest.fixture(scope="module")
def micro_whole(tmp_path_factory) -> Path:
    """The micro spec run once, uninterrupted, with its report."""
    from latent_gym.study import run_study

    out = tmp_path_factory.mktemp("micro") / "whole"
    result = run_study(micro_spec(), out, threads=1, log=quiet)
    assert result.ok, result.stages
    return out
