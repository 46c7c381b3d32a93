import pytest

from fakes import record_fake_episodes


@pytest.fixture
def recording(tmp_path):
    """A recording of ten short fake-env episodes (seeds 0..9, 32x32 frames)."""
    return record_fake_episodes(tmp_path / "rec", range(10))
