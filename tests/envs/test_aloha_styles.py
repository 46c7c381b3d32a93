"""ALOHA expert styles: "fast" keeps the original experts, "human" is smoother, slower and seeded."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import latent_gym.envs as lg_envs  # noqa: E402
from latent_gym.envs.aloha.experts import HumanPacing, PlanClock, minimum_jerk  # noqa: E402

lg_envs.register_all_envs()
ARM_SLOTS = np.r_[0:6, 7:13]
# Fast-style episode lengths on seed 0 before styles existed (benchmarks/results/expert_success.md).
FAST_LENGTHS_SEED_0 = {"AlohaTransferCube-v0": 190, "AlohaInsertion-v0": 204, "AlohaLiftPot-v0": 108, "AlohaPressStapler-v0": 56}


def rollout(name: str, seed: int, style: str, expert_seed: int | None = None) -> tuple[np.ndarray, bool]:
    """(actions of one expert episode, success)."""
    env = gym.make(f"latent_gym/{name}", obs_type="state")
    expert = env.unwrapped.make_expert(style=style, seed=expert_seed)
    obs, info = env.reset(seed=seed)
    actions, done = [], False
    while not done:
        action = expert(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env.close()
    return np.array(actions), bool(info["is_success"])


@pytest.mark.parametrize("name", list(FAST_LENGTHS_SEED_0))
def test_fast_style_is_the_original_expert(name):
    actions, success = rollout(name, seed=0, style="fast")
    assert success and len(actions) == FAST_LENGTHS_SEED_0[name]


@pytest.mark.parametrize("name", ["AlohaTransferCube-v0", "AlohaPressStapler-v0", "AlohaAdjustBottle-v0"])
def test_human_style_is_smoother_and_slower_and_still_succeeds(name):
    fast, fast_success = rollout(name, seed=2, style="fast")
    human, human_success = rollout(name, seed=2, style="human", expert_seed=2)
    assert fast_success and human_success
    assert len(human) > 1.2 * len(fast)
    fast_arm, human_arm = fast[:, ARM_SLOTS], human[:, ARM_SLOTS]
    # Largest joint-target change per step, and largest change of that change (joint acceleration).
    assert np.abs(np.diff(human_arm, axis=0)).max() < np.abs(np.diff(fast_arm, axis=0)).max()
    assert np.abs(np.diff(human_arm, 2, axis=0)).max() < 0.2 * np.abs(np.diff(fast_arm, 2, axis=0)).max()
    # No wrist spins: the human style never moves a joint target by more than 0.15 rad in a step.
    assert np.abs(np.diff(human_arm, axis=0)).max() < 0.15


def test_human_style_is_reproducible_per_seed_and_varies_across_seeds():
    first, _ = rollout("AlohaPressStapler-v0", seed=3, style="human", expert_seed=7)
    again, _ = rollout("AlohaPressStapler-v0", seed=3, style="human", expert_seed=7)
    other, _ = rollout("AlohaPressStapler-v0", seed=3, style="human", expert_seed=8)
    np.testing.assert_array_equal(first, again)
    # Same scene, other pacing seed: other timing.
    assert len(first) != len(other) or not np.allclose(first, other)


def test_unseeded_human_style_follows_the_env_seed_without_touching_its_stream():
    env = gym.make("latent_gym/AlohaPressStapler-v0", obs_type="state")
    base = env.unwrapped
    lengths = []
    for _ in range(2):
        expert = base.make_expert(style="human")
        obs, _ = env.reset(seed=11)
        state_before = base.np_random.bit_generator.state
        expert(obs)
        assert base.np_random.bit_generator.state == state_before
        done, steps = False, 1
        while not done:
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            done, steps = terminated or truncated, steps + 1
        lengths.append(steps)
    assert lengths[0] == lengths[1]
    env.close()


def test_unknown_style_is_rejected():
    env = gym.make("latent_gym/AlohaLiftPot-v0", obs_type="state")
    with pytest.raises(ValueError, match="style"):
        env.unwrapped.make_expert(style="slow")
    env.close()


def test_plan_clock_is_slower_and_pauses_after_grip_changes():
    fast = PlanClock("fast", HumanPacing(), None)
    assert [fast.advance_to(step, {5.0}) for step in range(4)] == [0.0, 1.0, 2.0, 3.0]
    pacing = HumanPacing(slowdown=(2.0, 2.0), pause_steps=(3, 3))
    clock = PlanClock("human", pacing, np.random.default_rng(0))
    plan_steps = [clock.advance_to(step, {2.0}) for step in range(10)]
    # Half a plan step per control step, a stop at the grip step for 3 control steps, then on.
    assert plan_steps == [0.0, 0.5, 1.0, 1.5, 2.0, 2.0, 2.0, 2.0, 2.5, 3.0]


def test_minimum_jerk_profile_starts_and_ends_at_rest():
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == pytest.approx(1.0) and minimum_jerk(0.5) == pytest.approx(0.5)
    epsilon = 1e-4
    assert minimum_jerk(epsilon) / epsilon < 1e-6 and (1 - minimum_jerk(1 - epsilon)) / epsilon < 1e-6


def test_human_approach_bends_between_the_same_end_points():
    from latent_gym.envs.aloha.experts import WaypointExpert

    def targets(spread: float) -> np.ndarray:
        env = gym.make("latent_gym/AlohaPressStapler-v0", obs_type="state")
        pacing = HumanPacing(slowdown=(1.5, 1.5), pause_steps=(5, 5), approach_spread=spread)
        expert = WaypointExpert(env.unwrapped, seed=0, pacing=pacing)
        obs, _ = env.reset(seed=0)
        actions = []
        for _ in range(70):  # the first segment ends at plan step 40 = control step 60
            action = expert(obs)
            actions.append(action)
            obs, *_ = env.step(action)
        env.close()
        return np.array(actions)

    straight, bent = targets(0.0), targets(0.05)
    np.testing.assert_allclose(bent[0], straight[0])
    np.testing.assert_allclose(bent[60:], straight[60:], atol=1e-6)
    assert np.abs(bent[30] - straight[30]).max() > 0.01
