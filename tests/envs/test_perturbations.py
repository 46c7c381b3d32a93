"""The seven perturbation axes: validation, determinism, and that each changes only what it names."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs.perturbations import (
    AXES,
    MAGNITUDES,
    MAX_LEVEL,
    VISUAL_AXES,
    PerturbationLevels,
    describe_level,
    reword_instruction,
)
from latent_gym.latent_envs import task_ids

LIFT = "latent_gym/FrankaLiftCube-v0"
TRANSFER = "latent_gym/AlohaTransferCube-v0"
SIZE = 48


def make(env_id=LIFT, **kwargs):
    return gym.make(env_id, obs_type="pixels_state", image_size=SIZE, **kwargs)


def rollout(env, seed, steps=4):
    """Frames, states, full qpos and the instruction of a short seeded rollout with fixed actions."""
    obs, info = env.reset(seed=seed)
    frames, states, qpos = [obs["pixels"]], [obs["state"]], [env.unwrapped.data.qpos.copy()]
    actions = np.random.default_rng(0).uniform(env.action_space.low, env.action_space.high, (steps, *env.action_space.shape))
    for action in actions.astype(np.float32):
        obs, *_ = env.step(action)
        frames.append(obs["pixels"])
        states.append(obs["state"])
        qpos.append(env.unwrapped.data.qpos.copy())
    return np.stack(frames), np.stack(states), np.stack(qpos), info["instruction"]


@pytest.mark.parametrize("bad", [-1, MAX_LEVEL + 1, 1.5, True, "2", None])
def test_bad_levels_are_named_value_errors(bad):
    with pytest.raises(ValueError, match=rf"perturbation 'light'.*got {bad!r}"):
        PerturbationLevels(light=bad)
    with pytest.raises(ValueError, match="perturbation 'camera'"):
        gym.make(LIFT, camera=bad)


def test_magnitudes_are_documented_for_every_axis_and_level():
    for axis in AXES:
        assert describe_level(axis, 0) == "none"
        for level in range(1, MAX_LEVEL + 1):
            assert MAGNITUDES.of(axis, level) is not None
            assert describe_level(axis, level)
    with pytest.raises(ValueError, match="'wind'"):
        MAGNITUDES.of("wind", 1)


@pytest.mark.parametrize("axis", AXES)
def test_same_seed_and_level_give_identical_episodes(axis):
    first, second = make(**{axis: 2}), make(**{axis: 2})
    try:
        a, b = rollout(first, 7), rollout(second, 7)
    finally:
        first.close()
        second.close()
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("axis", ["camera", "background", "light", "noise", "layout"])
def test_reset_result_does_not_depend_on_earlier_episodes(axis):
    # One env that has rendered other seeds (uploaded textures, moved cameras) must match a fresh one.
    used, fresh = make(**{axis: 3}), make(**{axis: 3})
    try:
        used.reset(seed=1)
        used.step(used.action_space.sample())
        used.reset(seed=2)
        obs_used, _ = used.reset(seed=3)
        obs_fresh, _ = fresh.reset(seed=3)
        np.testing.assert_array_equal(obs_used["pixels"], obs_fresh["pixels"])
    finally:
        used.close()
        fresh.close()


@pytest.mark.parametrize("env_id", [LIFT, TRANSFER])
@pytest.mark.parametrize("axis", VISUAL_AXES)
def test_visual_axes_change_pixels_but_not_physics(env_id, axis):
    plain, perturbed = make(env_id), make(env_id, **{axis: 3})
    try:
        frames0, states0, qpos0, _ = rollout(plain, 3)
        frames, states, qpos, _ = rollout(perturbed, 3)
    finally:
        plain.close()
        perturbed.close()
    np.testing.assert_array_equal(states, states0)
    # background adds a non-colliding backdrop body (no joint): qpos keeps its size and values.
    np.testing.assert_array_equal(qpos, qpos0)
    assert np.abs(frames.astype(int) - frames0).mean() > 1.0


def test_the_task_generator_is_not_consumed():
    plain, perturbed = make(), make(**{axis: 3 for axis in AXES})
    try:
        plain.reset(seed=11)
        perturbed.reset(seed=11)
        assert plain.unwrapped.np_random.bit_generator.state == perturbed.unwrapped.np_random.bit_generator.state
    finally:
        plain.close()
        perturbed.close()


def test_language_changes_only_the_instruction():
    plain, reworded = make(), make(language=1)
    try:
        instructions = plain.unwrapped.instructions
        frames0, states0, qpos0, canonical = rollout(plain, 5)
        frames, states, qpos, said = rollout(reworded, 5)
        assert canonical == instructions[0] == plain.unwrapped.instruction
        assert said in instructions[1:] and reworded.unwrapped.instruction == said
        for x, y in ((frames, frames0), (states, states0), (qpos, qpos0)):
            np.testing.assert_array_equal(x, y)
        # Level 1 picks among the paraphrases by seed; higher levels reword further.
        picked = {reworded.reset(seed=seed)[1]["instruction"] for seed in range(12)}
        assert len(picked) > 1 and picked <= set(instructions[1:])
    finally:
        plain.close()
        reworded.close()
    rng = np.random.default_rng(0)
    level3 = [reword_instruction(instructions, 3, rng) for _ in range(5)]
    assert all(text not in instructions and len(text) > len(instructions[0]) for text in level3)


@pytest.mark.parametrize("env_id", [LIFT, TRANSFER])
def test_robot_init_changes_only_robot_joints(env_id):
    plain, perturbed = make(env_id), make(env_id, robot_init=3)
    try:
        plain.reset(seed=2)
        perturbed.reset(seed=2)
        base = plain.unwrapped
        if env_id == LIFT:
            robot = np.asarray(base.controller.qpos_index)
        else:
            robot = np.concatenate([arm.qpos for arm in base.arms])
        q0, q = base.data.qpos, perturbed.unwrapped.data.qpos
        others = np.setdiff1d(np.arange(base.model.nq), robot)
        np.testing.assert_array_equal(q[others], q0[others])
        offset = np.abs(q[robot] - q0[robot])
        assert offset.max() > 0.01 and offset.max() <= MAGNITUDES.of("robot_init", 3).joint_noise + 1e-9
    finally:
        plain.close()
        perturbed.close()


@pytest.mark.parametrize("env_id", [LIFT, TRANSFER, "latent_gym/FrankaOpenDrawer-v0"])
def test_layout_places_distractors_clear_of_the_task(env_id):
    plain, cluttered = make(env_id), make(env_id, layout=1)  # level 1: distractors only, no object moved
    try:
        plain.reset(seed=4)
        cluttered.reset(seed=4)
        base, other = plain.unwrapped, cluttered.unwrapped
        state = other._perturbation_state
        count = MAGNITUDES.of("layout", 1).distractors
        assert len(state.distractor_bodies) == count
        # The task's own qpos (a prefix: the distractors' free joints come last) is that of level 0.
        np.testing.assert_array_equal(other.data.qpos[: base.model.nq], base.data.qpos)
        # Distractors are built inside the scene: the extent (and the renderer's clipping planes) stays.
        assert other.model.stat.extent == pytest.approx(base.model.stat.extent, rel=0.1)
        region = other.clutter_region
        for body, geom in zip(state.distractor_bodies, state.distractor_geoms):
            x, y, z = other.data.xpos[body]
            assert region[0][0] <= x <= region[0][1] and region[1][0] <= y <= region[1][1] and 0 < z < 0.05
            for contact in other.data.contact:
                if geom in (contact.geom1, contact.geom2):
                    names = {mujoco.mj_id2name(other.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in (contact.geom1, contact.geom2)}
                    assert any(n and n.startswith("table") for n in names), names
        # Distractors rest on the table: a few holding steps later they have barely moved.
        before = other.data.xpos[state.distractor_bodies].copy()
        hold = np.zeros(7, np.float32) if env_id != TRANSFER else cluttered.unwrapped._state_vector()[:14].astype(np.float32)
        for _ in range(3):
            cluttered.step(hold)
        assert np.abs(other.data.xpos[state.distractor_bodies] - before).max() < 0.005
    finally:
        plain.close()
        cluttered.close()


def test_layout_moves_loose_objects_at_higher_levels():
    plain, moved = make(), make(layout=3)
    try:
        plain.reset(seed=6)
        moved.reset(seed=6)
        cube0, cube = plain.unwrapped.body_position("cube"), moved.unwrapped.body_position("cube")
        shift = np.linalg.norm((cube - cube0)[:2])
        assert 0 < shift <= MAGNITUDES.of("layout", 3).object_shift + 1e-9
        assert cube[2] == pytest.approx(cube0[2])
    finally:
        plain.close()
        moved.close()


def test_noise_is_fresh_per_frame_and_render_repeats_the_observation():
    env = gym.make(LIFT, image_size=SIZE, noise=2, render_mode="rgb_array")
    plain = gym.make(LIFT, image_size=SIZE)
    try:
        obs, _ = env.reset(seed=0)
        clean, _ = plain.reset(seed=0)
        np.testing.assert_array_equal(env.render(), obs["pixels"])
        difference = obs["pixels"].astype(float) - clean["pixels"]
        assert 5 < difference.std() < 13  # sigma 9 grey levels, less where clipped
        action = np.zeros(7, np.float32)
        obs2, *_ = env.step(action)
        clean2, *_ = plain.step(action)
        assert not np.array_equal(obs2["pixels"].astype(float) - clean2["pixels"], difference)
    finally:
        env.close()
        plain.close()


def test_unseeded_resets_continue_reproducibly():
    first, second = make(camera=2, language=2), make(camera=2, language=2)
    try:
        runs = []
        for env in (first, second):
            env.reset(seed=9)
            runs.append([env.reset()[1]["instruction"] for _ in range(3)] + [env.unwrapped.model.cam_pos.copy()])
        assert runs[0][:3] == runs[1][:3]
        np.testing.assert_array_equal(runs[0][3], runs[1][3])
    finally:
        first.close()
        second.close()


@pytest.mark.parametrize("env_id", task_ids())
def test_check_env_with_every_axis_perturbed(env_id):
    env = gym.make(env_id, image_size=32, **{axis: 2 for axis in AXES})
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()
