import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, DistributedSampler, default_collate

from fakes import record_fake_episodes
from latent_gym.data import FramePairDataset, collate_frame_pairs, load_episodes, load_transitions, split_episodes


def test_items_match_the_episodes(recording):
    episodes = load_episodes(recording)
    dataset = FramePairDataset(recording, offsets=(1, 3), split="all")
    lengths = [len(e["actions"]) for e in episodes]
    assert len(dataset) == sum(max(n - k + 1, 0) for n in lengths for k in (1, 3))
    assert dataset.image_size == 32 and dataset.action_dim == 2
    seen_offsets = set()
    for index in range(0, len(dataset), 7):
        item = dataset[index]
        k = int(item["offset"])
        seen_offsets.add(k)
        which = int(np.searchsorted(dataset.episode_starts, dataset.pair_starts[index], side="right") - 1)
        episode = episodes[which]
        t = int(dataset.pair_starts[index] - dataset.episode_starts[which])
        assert t + k <= len(episode["actions"])  # never leaves the episode
        assert item["obs"].dtype == torch.uint8 and item["obs"].shape == (32, 32, 3)
        np.testing.assert_array_equal(item["obs"].numpy(), episode["pixels"][t])
        np.testing.assert_array_equal(item["next_obs"].numpy(), episode["pixels"][t + k])
        assert item["actions"].shape == (3, 2)
        np.testing.assert_array_equal(item["actions"][:k].numpy(), episode["actions"][t : t + k])
        assert not item["actions"][k:].any()  # zero padding
        np.testing.assert_array_equal(item["action"].numpy(), episode["actions"][t])
    assert seen_offsets == {1, 3}


def test_splits_are_by_episode_seeded_and_disjoint(recording):
    train = FramePairDataset(recording, split="train", val_fraction=0.3, seed=1)
    val = FramePairDataset(recording, split="val", val_fraction=0.3, seed=1)
    again = FramePairDataset(recording, split="val", val_fraction=0.3, seed=1)
    other = FramePairDataset(recording, split="val", val_fraction=0.3, seed=2)
    assert (train.num_episodes, val.num_episodes) == (7, 3)
    assert set(train.episode_seeds).isdisjoint(val.episode_seeds)
    assert sorted(train.episode_seeds + val.episode_seeds) == list(range(10))
    assert again.episode_seeds == val.episode_seeds
    assert other.episode_seeds != val.episode_seeds


def test_split_sizes():
    assert [len(part) for part in split_episodes(1, 0.1, 0)] == [1, 0]
    assert [len(part) for part in split_episodes(5, 0.1, 0)] == [4, 1]
    assert [len(part) for part in split_episodes(5, 0.0, 0)] == [5, 0]
    with pytest.raises(ValueError, match="val_fraction must be in"):
        split_episodes(5, 1.0, 0)


def test_dataloader_workers_and_distributed_sampler(recording):
    dataset = FramePairDataset(recording, split="all")
    halves = []
    for rank in range(2):
        sampler = DistributedSampler(dataset, num_replicas=2, rank=rank, shuffle=True, seed=0)
        loader = DataLoader(dataset, batch_size=8, sampler=sampler, num_workers=2, collate_fn=collate_frame_pairs)
        batches = list(loader)
        assert batches[0]["obs"].shape == (8, 32, 32, 3) and batches[0]["actions"].shape == (8, 5, 2)
        halves.append(torch.cat([b["obs"] for b in batches]))
    assert sum(len(h) for h in halves) >= len(dataset)


def test_numpy_collate_matches_default_collate(recording):
    dataset = FramePairDataset(recording, split="all")
    items = [dataset[i] for i in range(0, 40, 5)]
    ours, reference = collate_frame_pairs(items), default_collate(items)
    assert ours.keys() == reference.keys()
    for key in ours:
        assert ours[key].dtype == reference[key].dtype
        torch.testing.assert_close(ours[key], reference[key], rtol=0, atol=0)


def test_transitions_of_held_out_episodes(recording):
    transitions = load_transitions(recording, split="val", val_fraction=0.2, seed=0)
    val = FramePairDataset(recording, offsets=(1,), split="val", val_fraction=0.2, seed=0)
    assert len(transitions.obs) == len(val) == int(val.episode_lengths.sum())
    episodes = {e["seed"]: e for e in load_episodes(recording)}
    first = episodes[val.episode_seeds[0]]
    n = len(first["actions"])
    np.testing.assert_array_equal(transitions.obs[:n], first["pixels"][:-1])
    np.testing.assert_array_equal(transitions.next_obs[:n], first["pixels"][1:])
    np.testing.assert_array_equal(transitions.actions[:n], first["actions"])
    assert (transitions.episode[:n] == 0).all() and transitions.episode[-1] == val.num_episodes - 1


def test_bad_input_names_the_problem(tmp_path, recording):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        FramePairDataset(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="expected a latent_gym recording"):
        FramePairDataset(tmp_path / "empty")
    with pytest.raises(ValueError, match="split 'val' .* is empty"):
        FramePairDataset(record_fake_episodes(tmp_path / "one", [0]), split="val")
    with pytest.raises(ValueError, match="offsets must be"):
        FramePairDataset(recording, offsets=(0, 1))
    with pytest.raises(ValueError, match="split must be one of"):
        FramePairDataset(recording, split="test")
    with pytest.raises(ValueError, match="no frame pairs"):
        FramePairDataset(recording, offsets=(50,), split="all")


def test_mismatched_image_shapes_are_named(tmp_path):
    mixed = tmp_path / "mixed"
    record_fake_episodes(mixed, [0, 1])
    record_fake_episodes(mixed, [2], image_size=16)
    with pytest.raises(ValueError, match=r"mismatched episodes: .*seed_000000000002.*\(16, 16, 3\)"):
        FramePairDataset(mixed, split="all")


def test_dataset_without_pixels_is_named(tmp_path):
    import gymnasium as gym
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    storage = MinariStorage.new(
        tmp_path / "states",
        observation_space=gym.spaces.Box(-1, 1, (3,)),
        action_space=gym.spaces.Box(-1, 1, (2,)),
        jpeg_encoding=False,
    )
    storage.update_episodes(
        [
            EpisodeBuffer(
                observations=np.zeros((3, 3), np.float32),
                actions=np.zeros((2, 2), np.float32),
                rewards=[0.0, 0.0],
                terminations=[False, True],
                truncations=[False, False],
            )
        ]
    )
    with pytest.raises(ValueError, match="has no pixel observations"):
        FramePairDataset(tmp_path / "states", split="all")
