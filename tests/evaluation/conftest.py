"""Fixtures of the evaluation tests: the agents of ``fakes.agents`` (which also holds the task and its tiny kwargs)."""

from __future__ import annotations

import pytest

from fakes.agents import ExpertActionInObs, ExpertAgent, RandomAgent


@pytest.fixture
def expert() -> ExpertAgent:
    return ExpertAgent()


@pytest.fixture
def random_agent() -> RandomAgent:
    return RandomAgent(action_dim=7, seed=0)


@pytest.fixture
def expert_wrappers() -> list:
    return [ExpertActionInObs]
