import gymnasium as gym
import numpy as np
import pytest
from minari.data_collector.episode_buffer import EpisodeBuffer
from minari.dataset.minari_storage import MinariStorage

from fakes import record_fake_episodes
from latent_gym.data import FramePairDataset, load_episodes
from latent_gym.data.minari_io import recorded_seeds


def plain_minari(path, jpeg_encoding):
    frames = np.random.default_rng(0).integers(0, 256, (4, 32, 32, 3), dtype=np.uint8)
    storage = MinariStorage.new(
        path,
        observation_space=gym.spaces.Box(0, 255, (32, 32, 3), np.uint8),
        action_space=gym.spaces.Box(-1, 1, (2,), np.float32),
        jpeg_encoding=jpeg_encoding,
    )
    storage.update_episodes(
        [
            EpisodeBuffer(
                observations=frames,
                actions=np.ones((3, 2), np.float32),
                rewards=[0.0] * 3,
                terminations=[False, False, True],
                truncations=[False] * 3,
            )
        ]
    )
    return frames


def test_half_written_episodes_are_ignored(tmp_path):
    record_fake_episodes(tmp_path, [0, 1])
    (tmp_path / ".partial" / "junk").mkdir(parents=True)
    (tmp_path / ".partial" / "junk" / "main_data.hdf5").write_bytes(b"not hdf5")
    assert recorded_seeds(tmp_path) == {0, 1}
    assert len(load_episodes(tmp_path)) == 2


def test_plain_minari_dataset_loads(tmp_path):
    (tmp_path / "ds").mkdir()
    frames = plain_minari(tmp_path / "ds" / "data", jpeg_encoding=False)
    (episode,) = load_episodes(tmp_path / "ds")
    np.testing.assert_array_equal(episode["pixels"], frames)
    assert episode["actions"].shape == (3, 2)
    assert len(FramePairDataset(tmp_path / "ds", offsets=(1,), split="all")) == 3


def test_jpeg_frames_are_refused(tmp_path):
    pytest.importorskip("PIL")
    plain_minari(tmp_path / "jpeg", jpeg_encoding=True)
    with pytest.raises(ValueError, match="JPEG-encoded frames"):
        load_episodes(tmp_path / "jpeg")


def test_corrupt_metadata_is_named(tmp_path):
    record_fake_episodes(tmp_path, [3])
    episode_dir = tmp_path / "episodes" / "seed_000000000003"
    (episode_dir / "main_data.hdf5").write_bytes(b"truncated")
    with pytest.raises(ValueError, match="cannot read the episode file .*seed_000000000003"):
        load_episodes(tmp_path)
    (episode_dir / "latent_gym.json").write_text("{not json")
    with pytest.raises(ValueError, match="corrupt metadata file .*seed_000000000003"):
        load_episodes(tmp_path)
