"""Behaviour of the Franka Panda tasks through the public gym.make interface."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.envs import make_expert
from latent_gym.envs.franka import FRANKA_TASKS

FRANKA_IDS = [f"latent_gym/{name}" for name, _, _ in FRANKA_TASKS]
SMALL = 32


@pytest.fixture
def make():
    """``make(env_id, **kwargs)``: gym.make with small images; every env is closed after the test."""
    made: list[gym.Env] = []

    def factory(env_id: str, **kwargs) -> gym.Env:
        kwargs.setdefault("image_size", SMALL)
        made.append(gym.make(env_id, **kwargs))
        return made[-1]

    yield factory
    for env in made:
        env.close()


def test_every_task_is_registered():
    names = {name for name, _, _ in FRANKA_TASKS}
    assert names == {
        "FrankaLiftCube-v0",
        "FrankaPlaceBlock-v0",
        "FrankaStackBlocks-v0",
        "FrankaOpenDrawer-v0",
        "FrankaCloseDrawer-v0",
        "FrankaStackBowls-v0",
        "FrankaPlaceBlockInDrawer-v0",
        "FrankaOpenDrawerPlaceBlock-v0",
        "FrankaPushBlock-v0",
        "FrankaPressButton-v0",
    }
    for env_id in FRANKA_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("obs_type", ["pixels_state", "pixels_agent_pos", "state"])
@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_check_env_passes(env_id, obs_type, make):
    env = make(env_id, obs_type=obs_type, render_mode="rgb_array")
    check_env(env.unwrapped)


@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_spaces_and_metadata(env_id, make):
    env = make(env_id, obs_type="pixels_state")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
    assert env.action_space is not make(env_id).action_space  # no sampling RNG shared between envs
    assert env.metadata["render_fps"] == 20
    assert env.unwrapped.control_dt == pytest.approx(0.05)
    obs, info = env.reset(seed=0)
    assert obs["pixels"].shape == (SMALL, SMALL, 3) and obs["pixels"].dtype == np.uint8
    assert obs["state"].shape == (15,)
    assert obs in env.observation_space
    assert isinstance(info["is_success"], bool)


def test_state_holds_tool_pose_gripper_joints_and_the_cube(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    state, _ = env.reset(seed=1)
    base = env.unwrapped
    position, _ = base.tool_pose()
    np.testing.assert_allclose(state[:3], position)
    assert np.linalg.norm(state[3:7]) == pytest.approx(1.0)
    assert state[7] == pytest.approx(0.08, abs=1e-6)  # gripper starts fully open
    np.testing.assert_allclose(state[8:15], base.data.qpos[:7])
    cube = base.body_position("cube")
    np.testing.assert_allclose(state[15:18], cube)  # then the cube: position, quaternion, offset from the tool
    assert np.linalg.norm(state[18:22]) == pytest.approx(1.0)
    np.testing.assert_allclose(state[22:25], cube - position)
    assert state.shape == (25,) == env.observation_space.shape


# obs_type="state": 15 proprioceptive values + 10 per observed body (+ a drawer's 7, the buttons' 2).
STATE_SIZES = {"FrankaLiftCube-v0": 25, "FrankaOpenDrawer-v0": 32, "FrankaPressButton-v0": 37, "FrankaPlaceBlockInDrawer-v0": 42}


@pytest.mark.parametrize("name", sorted(STATE_SIZES))
def test_state_observes_the_task_objects_and_tracks_them(name, make):
    env = make(f"latent_gym/{name}", obs_type="state")
    state, _ = env.reset(seed=0)
    assert state.shape == (STATE_SIZES[name],) == env.observation_space.shape
    moved = state
    for _ in range(5):
        moved = env.step(np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32))[0]
    # The offsets from the tool follow the tool down; the proprioceptive part matches pixels_state.
    assert not np.allclose(moved[15:], state[15:])
    with_pixels = make(f"latent_gym/{name}", obs_type="pixels_state").reset(seed=0)[0]
    np.testing.assert_allclose(with_pixels["state"], state[:15])
    lerobot_style = make(f"latent_gym/{name}", obs_type="pixels_agent_pos").reset(seed=0)[0]
    assert set(lerobot_style) == {"pixels", "agent_pos"}  # LeRobot's name for the same vector
    np.testing.assert_array_equal(lerobot_style["agent_pos"], with_pixels["state"])


@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_same_seed_gives_identical_frames_and_other_seeds_differ(env_id, make):
    env_a, env_b = make(env_id), make(env_id)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(3, 7)).astype(np.float32)
    frames = []
    for env in (env_a, env_b):
        obs, _ = env.reset(seed=7)
        run = [obs["pixels"]]
        for action in actions:
            run.append(env.step(action)[0]["pixels"])
        frames.append(np.stack(run))
    np.testing.assert_array_equal(frames[0], frames[1])
    other, _ = env_a.reset(seed=8)
    assert not np.array_equal(other["pixels"], frames[0][0])


@pytest.mark.parametrize(
    "action, message",
    [(np.zeros(6), "shape"), (np.zeros((1, 7)), "shape"), (np.array([0, 0, np.nan, 0, 0, 0, 0]), "finite")],
)
def test_bad_actions_raise_value_error_naming_the_problem(action, message, make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_async_vector_env_steps(env_id, request):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="async", obs_type="state")
    request.addfinalizer(envs.close)
    obs, info = envs.reset(seed=[0, 1])
    size = envs.single_observation_space.shape[0]
    assert obs.shape == (2, size) and size > 15  # the objects follow the 15 proprioceptive values
    assert not np.allclose(obs[0], obs[1])
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (2, size) and reward.shape == (2,)
    assert info["is_success"].shape == (2,)


def test_several_cameras_give_a_dict_and_render_matches_the_first(make):
    env = make("latent_gym/FrankaPlaceBlock-v0", cameras=("front", "wrist", "side", "top"), render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    pixels = obs["pixels"]
    assert set(pixels) == {"front", "wrist", "side", "top"}
    assert all(image.shape == (SMALL, SMALL, 3) for image in pixels.values())
    assert not np.array_equal(pixels["front"], pixels["wrist"])
    np.testing.assert_array_equal(env.render(), pixels["front"])


def test_render_equals_pixels_after_a_step(make):
    env = make("latent_gym/FrankaStackBlocks-v0", render_mode="rgb_array")
    env.reset(seed=0)
    obs, *_ = env.step(np.full(7, 0.5, np.float32))
    np.testing.assert_array_equal(env.render(), obs["pixels"])


def test_front_image_is_upright(make):
    """The table (lit, bottom) must be brighter than the empty background (top)."""
    env = make("latent_gym/FrankaLiftCube-v0", image_size=64)
    image = env.reset(seed=0)[0]["pixels"].astype(float)
    assert image[-8:].mean() > image[:8, :8].mean() + 40


def test_image_size_224_and_high_quality_render(make):
    fast = make("latent_gym/FrankaLiftCube-v0", image_size=224)
    pretty = make("latent_gym/FrankaLiftCube-v0", image_size=224, high_quality_render=True)
    fast_image = fast.reset(seed=0)[0]["pixels"]
    pretty_image = pretty.reset(seed=0)[0]["pixels"]
    assert fast_image.shape == pretty_image.shape == (224, 224, 3)
    assert not np.array_equal(fast_image, pretty_image)  # other meshes and shadows
    assert pretty.unwrapped.model.vis.quality.shadowsize > 0
    assert fast.unwrapped.model.vis.quality.shadowsize == 0


def test_unknown_camera_is_rejected(make):
    with pytest.raises(ValueError, match="camera"):
        make("latent_gym/FrankaLiftCube-v0", cameras="ceiling")


def test_zero_action_holds_the_tool_and_deltas_move_it_by_the_documented_scale(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    start, _ = base.tool_pose()
    for _ in range(5):
        env.step(np.zeros(7, np.float32))
    held, _ = base.tool_pose()
    assert np.linalg.norm(held - start) < 0.003
    for axis in range(3):
        before, _ = base.tool_pose()
        action = np.zeros(7, np.float32)
        action[axis] = 0.6
        env.step(action)
        env.step(np.zeros(7, np.float32))  # let the servos settle on the goal
        moved = base.tool_pose()[0] - before
        assert moved[axis] == pytest.approx(0.6 * 0.05, rel=0.2)
        assert np.abs(np.delete(moved, axis)).max() < 0.006


def test_gripper_command_opens_and_closes(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    close = np.zeros(7, np.float32)
    close[6] = 1.0
    for _ in range(3):
        state = env.step(close)[0]
    assert state[7] < 0.005
    for _ in range(3):
        state = env.step(-close)[0]
    assert state[7] > 0.075


def _run_expert(env, seed, noise=0.0, max_steps=None, style="human"):
    obs, info = env.reset(seed=seed)
    expert = make_expert(env, noise=noise, style=style)
    expert.reset(seed=seed)
    for step in range(max_steps or 10_000):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        if terminated or truncated:
            return info, terminated, truncated, step + 1
    return info, terminated, truncated, max_steps


def test_success_terminates_the_episode_with_reward_one(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    info, terminated, truncated, steps = _run_expert(env, seed=0)
    assert info["is_success"] and terminated and not truncated
    assert steps < 150
    assert env.unwrapped._reward() == 1.0


def test_a_cube_high_in_the_air_but_not_held_is_no_success_and_earns_no_lift_reward(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    info, terminated, _, _ = _run_expert(env, seed=0, style="fast")
    assert info["is_success"] and terminated and base.grasping("cube")  # the expert's lift is held
    env.reset(seed=0)
    base.set_free_body("cube", (0.5, 0.0, 0.15))  # knocked or squeezed out of the fingers: flying
    obs, reward, terminated, _, info = env.step(np.zeros(7, np.float32))
    assert info["lift"] > base.LIFT_HEIGHT and not info["is_success"] and not terminated
    assert reward <= 0.25  # the reach term alone: lifting counts only while grasped


def test_lift_cube_pays_grasp_and_lift_only_for_a_cube_held_between_the_pads(make, monkeypatch):
    import mujoco

    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    cube = np.array([0.5, 0.0, 0.02 + 0.5 * base.LIFT_HEIGHT])  # half-way up: no success yet
    base.set_free_body("cube", cube)
    mujoco.mj_kinematics(base.model, base.data)
    pointing_down = np.diag([1.0, -1.0, -1.0])  # the tool's z axis runs down the fingers
    monkeypatch.setattr(base, "grasping", lambda body: True)  # both pads on the cube, wherever it is

    def reward_with(cube_below_tool: float, opening: float = 0.04, squeezing: bool = True) -> tuple[float, bool]:
        monkeypatch.setattr(base, "gripper_opening", lambda: opening)
        monkeypatch.setattr(base, "squeezing", lambda margin=0.01: squeezing)
        tool = cube + (0.0, 0.0, cube_below_tool)
        monkeypatch.setattr(base, "tool_pose", lambda: (tool, pointing_down))
        monkeypatch.setattr(base, "_tool_position", lambda: tool)
        return base._reward(), base.held()

    carried, held = reward_with(0.01)  # between the pads, as the expert holds it
    assert held and carried > 0.25 * 0.9 + 0.25 + 0.5 * 0.5 - 1e-3
    for grip in (reward_with(-0.012), reward_with(0.03), reward_with(0.01, opening=0.02), reward_with(0.01, squeezing=False)):
        # squeezed up out of the fingers; pinched at the top edges by the fingertips; pads closed past a
        # corner; pads resting on the cube with the gripper commanded open
        assert grip[1] is False and grip[0] <= 0.25  # the reach term only


def test_squeezing_means_the_gripper_is_commanded_narrower_than_it_is_open(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    assert not base.squeezing()  # open and commanded open
    close = np.array([0, 0, 0, 0, 0, 0, 1.0], np.float32)
    env.step(close)
    assert base.squeezing() and base.gripper_opening() > 0.01  # closing: the fingers lag the command
    for _ in range(3):
        env.step(close)
    assert not base.squeezing()  # closed on nothing: at the commanded width


def test_lift_cube_reach_reward_wants_the_fingers_square_to_the_cube(make):
    import mujoco

    from latent_gym.envs.franka.experts import tool_position_and_yaw
    from latent_gym.envs.franka.pick_place import square_alignment

    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    _, tool_yaw = tool_position_and_yaw(base)
    cube = base.body_position("cube")

    def with_cube_yaw(offset: float) -> tuple[float, float]:
        base.set_free_body("cube", cube, tool_yaw + offset)
        mujoco.mj_kinematics(base.model, base.data)
        return square_alignment(base, "cube"), base._reward()

    square, square_reward = with_cube_yaw(0.0)
    assert square == pytest.approx(1.0, abs=1e-6)
    assert with_cube_yaw(np.pi / 2)[0] == pytest.approx(1.0, abs=1e-6)  # the next face
    corner, corner_reward = with_cube_yaw(np.pi / 4)
    assert corner == pytest.approx(0.0, abs=1e-6) and corner_reward == pytest.approx(
        0.5 * square_reward, rel=1e-6
    )  # reach term only, halved


def test_reach_reward_wants_the_tool_near_and_pointing_down(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    env.reset(seed=0)
    base = env.unwrapped
    assert base.tool_upright() == pytest.approx(1.0, abs=1e-3)
    cube = base.body_position("cube")
    far = base.reach_reward(cube)
    assert 0.05 < far < 0.2  # the tool starts about 30 cm above: still on the slope
    assert base.reach_reward(base.tool_pose()[0]) == pytest.approx(base.tool_upright())
    tilt = np.zeros(7, np.float32)
    tilt[3] = 1.0  # roll
    for _ in range(4):
        env.step(tilt)
    assert base.tool_upright() < 0.8 and base.reach_reward(cube) < far


def test_success_can_be_configured_not_to_terminate(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state", terminate_on_success=False, max_episode_steps=40)
    info, terminated, truncated, steps = _run_expert(env, seed=0, style="fast")
    assert not terminated and truncated and steps == 40
    assert info["is_success"]  # still lifted when the time limit hits


def test_time_limit_truncates(make):
    env = make("latent_gym/FrankaOpenDrawer-v0", obs_type="state", max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(np.zeros(7, np.float32))
    assert truncated and not terminated and not info["is_success"]


def test_make_expert_validates_noise_and_env(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    with pytest.raises(ValueError, match="noise"):
        make_expert(env, noise=-0.1)
    with pytest.raises(ValueError, match="noise"):
        make_expert(env, noise=float("nan"))
    with pytest.raises(TypeError, match="expert"):
        make_expert(gym.make("CartPole-v1"))


def test_noisy_expert_actions_differ_but_stay_in_bounds(make):
    env = make("latent_gym/FrankaLiftCube-v0", obs_type="state")
    obs, _ = env.reset(seed=0)
    clean, noisy = make_expert(env, noise=0.0), make_expert(env, noise=0.3)
    noisy.reset(seed=0)
    a, b = clean(obs), noisy(obs)
    assert a.dtype == b.dtype == np.float32
    assert not np.allclose(a, b)
    assert np.all(np.abs(b) <= 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("style", ["human", "fast"])
@pytest.mark.parametrize("env_id", FRANKA_IDS)
def test_expert_succeeds_at_least_90_percent(env_id, style, make):
    env = make(env_id, obs_type="state")
    successes = [_run_expert(env, seed=1000 + episode, style=style)[0]["is_success"] for episode in range(10)]
    assert np.mean(successes) >= 0.9, successes
