"""Fixtures of the training tests: a tiny recorded dataset."""

from __future__ import annotations

import pytest

from fakes import write_square_recording


@pytest.fixture(scope="session")
def square_data(tmp_path_factory):
    """Path of a 6-episode, 16x16 recording shared by the training tests (read-only)."""
    return str(write_square_recording(tmp_path_factory.mktemp("square") / "rec"))
