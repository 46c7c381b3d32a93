"""Fixtures of the latent action model tests."""

import pytest
import torch

from fakes import moving_square_pairs


@pytest.fixture
def square_pairs():
    obs, next_obs, shifts = moving_square_pairs(32)
    return obs, next_obs, shifts


@pytest.fixture(autouse=True)
def _seeded():
    torch.manual_seed(0)
    yield
