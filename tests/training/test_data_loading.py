import numpy as np
import torch

from latent_gym.training.data_loading import ResumableDistributedSampler, prepare_batch
from latent_gym.training.distributed import DistContext


def test_sampler_started_mid_epoch_yields_the_rest_of_the_same_epoch():
    data = list(range(23))
    full = ResumableDistributedSampler(data, DistContext(), seed=3)
    full.set_epoch(2)
    order = list(full)
    resumed = ResumableDistributedSampler(data, DistContext(), seed=3)
    resumed.set_epoch(2)
    resumed.set_start_index(10)
    assert list(resumed) == order[10:]
    assert len(resumed) == len(order) - 10
    full.set_epoch(3)
    assert list(full) != order  # a new epoch reshuffles


def test_ranks_split_an_epoch_without_overlap():
    data = list(range(20))
    shards = []
    for rank in range(2):
        sampler = ResumableDistributedSampler(data, DistContext(rank=rank, world_size=2), seed=0)
        sampler.set_epoch(0)
        shards.append(list(sampler))
    assert not set(shards[0]) & set(shards[1])
    assert sorted(shards[0] + shards[1]) == data


def test_prepare_batch_resizes_frames_like_every_other_path():
    from latent_gym.frames import resize_frames

    frames = torch.full((2, 32, 32, 3), 200, dtype=torch.uint8)
    frames[:, :, :16] = 40
    batch = prepare_batch({"obs": frames, "next_obs": frames, "actions": torch.zeros(2, 7)}, torch.device("cpu"), 16)
    assert batch["obs"].shape == (2, 16, 16, 3) and batch["obs"].dtype == torch.uint8
    np.testing.assert_array_equal(batch["obs"].numpy(), resize_frames(frames.numpy(), 16))
    assert batch["actions"].shape == (2, 7)
    same = prepare_batch({"obs": frames}, torch.device("cpu"), 32)
    assert torch.equal(same["obs"], frames)
