"""MujocoTaskEnv's shared behaviour: instructions on every registered task and the instruction kwarg."""

import gymnasium as gym
import pytest

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs.mujoco_task import MujocoTaskEnv
from latent_gym.latent_envs import task_ids

LIFT = "latent_gym/FrankaLiftCube-v0"


def task_class(env_id: str) -> type:
    entry_point = gym.spec(env_id).entry_point
    return gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point


@pytest.mark.parametrize("env_id", task_ids())
def test_every_registered_task_declares_instructions(env_id):
    cls = task_class(env_id)
    assert issubclass(cls, MujocoTaskEnv)
    instructions = cls.instructions
    assert isinstance(instructions, tuple) and len(instructions) >= 1, f"{cls.__name__} has no instructions"
    assert all(isinstance(text, str) and text.strip() for text in instructions)
    assert len(set(instructions)) == len(instructions), f"{cls.__name__} repeats an instruction"


def test_instruction_is_an_attribute_and_in_the_reset_info():
    env = gym.make(LIFT, obs_type="state")
    try:
        canonical = env.unwrapped.instructions[0]
        assert env.unwrapped.instruction == canonical  # known before the first reset
        _, info = env.reset(seed=0)
        assert info["instruction"] == canonical
        _, _, _, _, step_info = env.step(env.action_space.sample())
        assert "instruction" not in step_info  # only at reset
    finally:
        env.close()


def test_instruction_kwarg_picks_a_paraphrase_by_index():
    instructions = task_class(LIFT).instructions
    assert len(instructions) >= 3
    env = gym.make(LIFT, obs_type="state", instruction=2)
    try:
        assert env.unwrapped.instruction == instructions[2]
        for seed in (0, 1):
            assert env.reset(seed=seed)[1]["instruction"] == instructions[2]
    finally:
        env.close()


@pytest.mark.parametrize("bad", [-1, 99, 1.0, True, "2"])
def test_bad_instruction_index_is_a_named_value_error(bad):
    with pytest.raises(ValueError, match=rf"instruction.*FrankaLiftCubeEnv\.instructions, got {bad!r}"):
        gym.make(LIFT, obs_type="state", instruction=bad)


def test_instruction_and_language_perturbation_exclude_each_other():
    with pytest.raises(ValueError, match=r"instruction=1.*language=2"):
        gym.make(LIFT, obs_type="state", instruction=1, language=2)


def test_vector_envs_report_each_sub_envs_instruction():
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(LIFT, obs_type="state", language=1) for _ in range(2)])
    try:
        _, infos = envs.reset(seed=[3, 4])
        said = list(infos["instruction"])
        assert len(said) == 2 and all(text in task_class(LIFT).instructions[1:] for text in said)
        assert said == [envs.envs[0].unwrapped.instruction, envs.envs[1].unwrapped.instruction]
    finally:
        envs.close()


def test_a_task_without_instructions_is_refused():
    cls = task_class(LIFT)
    bare = type("NoWordsEnv", (cls,), {"instructions": ()})
    with pytest.raises(TypeError, match="NoWordsEnv declares no instructions"):
        bare(obs_type="state")
