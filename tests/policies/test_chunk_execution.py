"""ChunkExecutor: open-loop queues and temporal ensembling, per env."""

import numpy as np
import pytest

from latent_gym.policies.acting import ChunkExecutor


def _chunk(start, length=4, dim=2):
    return np.stack([np.full(dim, start + i, dtype=np.float32) for i in range(length)])


def test_open_loop_runs_the_first_steps_then_asks_again():
    executor = ChunkExecutor("open-loop", steps=2, decay=0.0)
    executor.resize(2)
    assert executor.needs() == [0, 1]
    executor.push([0, 1], np.stack([_chunk(0), _chunk(10)]))
    np.testing.assert_array_equal(executor.pop()[:, 0], [0, 10])
    assert executor.needs() == []
    np.testing.assert_array_equal(executor.pop()[:, 0], [1, 11])
    assert executor.needs() == [0, 1]  # only `steps` of each chunk run


def test_clear_restarts_only_the_named_envs():
    executor = ChunkExecutor("open-loop", steps=4, decay=0.0)
    executor.resize(2)
    executor.push([0, 1], np.stack([_chunk(0), _chunk(10)]))
    executor.pop()
    executor.clear([1])
    assert executor.needs() == [1]


def test_ensemble_averages_overlapping_chunks_with_older_ones_weighted_more():
    decay = 0.5
    executor = ChunkExecutor("ensemble", steps=4, decay=decay)
    executor.resize(1)
    executor.push([0], _chunk(0)[None])
    assert executor.pop()[0, 0] == 0
    executor.push([0], _chunk(100)[None])  # second chunk: step 1 of the first (1) and step 0 of this (100)
    weights = np.exp(-decay * np.arange(2))
    assert executor.pop()[0, 0] == pytest.approx((weights * [1, 100]).sum() / weights.sum())


def test_pop_without_a_chunk_is_an_error():
    executor = ChunkExecutor("open-loop", steps=1, decay=0.0)
    executor.resize(1)
    with pytest.raises(RuntimeError, match="no queued action"):
        executor.pop()
