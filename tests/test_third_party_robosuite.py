"""make_robosuite on Lift and Door, through every wrapper (latent_gym/third_party.py).

robosuite is not a dependency of latent_gym (see ROBOSUITE_INSTALL), so this file is skipped
where it does not import.
"""

from functools import partial

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip(
    "robosuite",
    reason='robosuite is installed apart: pip install "latent-gym[robosuite]" && pip install --no-deps robosuite==1.5.2',
)

from fakes.agents import PixelMeanAgent  # noqa: E402
from latent_gym.third_party import make_robosuite, make_third_party_env  # noqa: E402

TASKS = ("Lift", "Door")
SIZE = 16
STEPS = 4


@pytest.fixture(scope="module")
def tiny_lam():
    import torch

    from latent_gym.lam import LAMConfig, build

    torch.manual_seed(0)
    return build(LAMConfig(paradigm="lapo", regularizer="ae", latent_dim=4, image_size=SIZE, width=4, depth=2)).eval()


def sim_state(env) -> np.ndarray:
    return env.unwrapped.robosuite_env.sim.get_state().flatten()


def fixed_actions(env, seed: int = 0) -> list[np.ndarray]:
    return [np.random.default_rng(seed + t).uniform(-1, 1, env.action_space.shape).astype(np.float32) for t in range(STEPS)]


def put_task_in_success_state(env, task: str) -> None:
    """Lift: the cube 10 cm above its rest; Door: the hinge opened past robosuite's 0.3 rad."""
    robosuite_env = env.unwrapped.robosuite_env
    sim = robosuite_env.sim
    if task == "Lift":
        joint = robosuite_env.cube.joints[0]
        pose = sim.data.get_joint_qpos(joint).copy()
        pose[2] += 0.1
        sim.data.set_joint_qpos(joint, pose)
    else:
        sim.data.qpos[robosuite_env.hinge_qpos_addr] = 0.6
    sim.forward()


@pytest.mark.parametrize("task", TASKS)
def test_spaces_controller_and_success_follow_latent_gym_conventions(task):
    from gymnasium.utils.env_checker import check_env

    env = make_robosuite(task, image_size=SIZE)
    try:
        assert env.action_space == gym.spaces.Box(-1, 1, (7,), np.float32)
        controller = env.unwrapped.robosuite_env.robots[0].part_controllers["right"]
        assert (controller.name, controller.input_type) == ("OSC_POSE", "delta")
        np.testing.assert_allclose(controller.output_max, [0.05, 0.05, 0.05, 0.5, 0.5, 0.5])
        assert env.metadata["render_fps"] == 20
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs) and obs["state"].shape == (50,)
        assert info["is_success"] is False
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and (terminated, truncated, info["is_success"]) == (False, False, False)
        assert obs["pixels"].std() > 0 and np.array_equal(env.render(), obs["pixels"])

        put_task_in_success_state(env, task)
        _, reward, _, _, info = env.step(np.zeros(7, np.float32))
        assert info["is_success"] is True and reward == 1.0, "robosuite's own sparse reward agrees"
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


@pytest.mark.parametrize(
    "kwargs, problem",
    [
        ({"env_name": "NoSuchTask"}, "env_name must be one of"),
        ({"robots": "NoSuchRobot"}, "robots must be one of"),
        ({"camera": "no_such_camera"}, r"camera must be one of \[.*'agentview'"),
        ({"robots": "Baxter"}, "Baxter on Lift takes 14-dim actions; the adapter is for one single-arm robot"),
    ],
)
def test_values_robosuite_does_not_have_are_named(kwargs, problem):
    with pytest.raises(ValueError, match=rf"make_robosuite: {problem}"):
        make_robosuite(image_size=SIZE, **kwargs)


@pytest.mark.parametrize("task", TASKS)
def test_reset_seed_repeats_the_initial_state_whatever_ran_before(task):
    env = make_robosuite(task, image_size=SIZE)
    other = make_robosuite(task, image_size=SIZE)
    try:
        reference, _ = env.reset(seed=5)
        reference_state = sim_state(env)
        for seed in (1, 2):  # other episodes, with steps, in between
            env.reset(seed=seed)
            for action in fixed_actions(env):
                env.step(action)
        again, _ = env.reset(seed=5)
        np.testing.assert_array_equal(sim_state(env), reference_state)
        np.testing.assert_array_equal(again["state"], reference["state"])
        np.testing.assert_array_equal(again["pixels"], reference["pixels"])
        other.reset()
        fresh, _ = other.reset(seed=5)
        np.testing.assert_array_equal(sim_state(other), reference_state)
        np.testing.assert_array_equal(fresh["pixels"], reference["pixels"])

        env.reset(seed=6)
        assert not np.array_equal(sim_state(env), reference_state), "another seed places the scene elsewhere"
        env.reset()
        unseeded = sim_state(env)
        env.reset()
        assert not np.array_equal(sim_state(env), unseeded), "unseeded resets go on drawing new scenes"
    finally:
        env.close()
        other.close()


@pytest.mark.parametrize("task", TASKS)
def test_frames_are_upright_robosuites_own_camera_flipped(task):
    """robosuite's own camera observations are bottom row first (OpenGL's order); ours are not."""
    import robosuite

    env = make_robosuite(task, image_size=32)
    own = robosuite.make(
        task, robots="Panda", has_renderer=False, has_offscreen_renderer=True, use_camera_obs=False, hard_reset=False, seed=0
    )
    try:
        obs, _ = env.reset(seed=0)
        own.sim.set_state_from_flattened(sim_state(env))
        own.sim.forward()
        theirs = own.sim.render(camera_name="agentview", width=32, height=32).astype(float)
        ours = obs["pixels"].astype(float)
        # Ours draw without shadows and multisampling (Door's shadows are large), hence no exact match;
        # measured at 32 px: 2 (Lift) and 15 (Door) grey levels from robosuite's flipped frame, 50-90 unflipped.
        flipped, unflipped = np.abs(ours - theirs[::-1]).mean(), np.abs(ours - theirs).mean()
        assert flipped < 25 and flipped < unflipped / 3, (flipped, unflipped)
    finally:
        env.close()
        own.close()


@pytest.mark.parametrize("task", TASKS)
def test_record_frame_pairs_round_trip(task, tmp_path):
    from latent_gym.data import load_episodes
    from latent_gym.wrappers import RecordFramePairs

    env = RecordFramePairs(make_robosuite(task, image_size=SIZE, horizon=STEPS), tmp_path, task_id=f"robosuite/{task}")
    obs, _ = env.reset(seed=3)
    frames, actions, success = [obs["pixels"].copy()], fixed_actions(env), []
    for action in actions:
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(obs["pixels"].copy())
        success.append(info["is_success"])
    env.close()
    assert truncated and not terminated, "robosuite's horizon ends the episode as a truncation"
    (episode,) = load_episodes(tmp_path)
    np.testing.assert_array_equal(episode["pixels"], np.stack(frames))
    np.testing.assert_array_equal(episode["actions"], np.stack(actions))
    np.testing.assert_array_equal(episode["is_success"], success)
    assert episode["seed"] == 3 and episode["truncations"][-1] and episode["task_id"] == f"robosuite/{task}"


@pytest.mark.parametrize("task", TASKS)
def test_annotate_and_score_with_a_tiny_lam(task, tiny_lam):
    from latent_gym.scoring.transitions import score_transitions
    from latent_gym.wrappers import AnnotateLatentActions, ScoreLatentActions

    env = ScoreLatentActions(AnnotateLatentActions(make_robosuite(task, image_size=SIZE, horizon=STEPS), tiny_lam), tiny_lam)
    try:
        obs, _ = env.reset(seed=0)
        for action in fixed_actions(env):
            previous = obs["pixels"]
            obs, _, terminated, truncated, info = env.step(action)
            expected = score_transitions(tiny_lam, previous[None], obs["pixels"][None], predict=False).latents[0]
            np.testing.assert_allclose(info["latent_action"], expected, rtol=1e-5, atol=1e-6)
        assert truncated
        metrics = info["lam_metrics"]
        assert metrics["steps"] == STEPS and metrics["scored_steps"] == STEPS
        assert np.isfinite(metrics["ssim_gain"]) and np.isfinite(metrics["mse_gain"])
    finally:
        env.close()


def annotated_pairs(task: str, lam, seeds=(0, 1)):
    """(z, a) pairs of short random-action episodes, one episode per seed."""
    from latent_gym.decoders import LatentActionPairs
    from latent_gym.wrappers import AnnotateLatentActions

    env = AnnotateLatentActions(make_robosuite(task, image_size=SIZE, horizon=STEPS), lam)
    latents, actions, episodes = [], [], []
    for episode, seed in enumerate(seeds):
        env.reset(seed=seed)
        for action in fixed_actions(env, seed):
            info = env.step(action)[-1]
            latents.append(info["latent_action"])
            actions.append(action)
            episodes.append(episode)
    env.close()
    return LatentActionPairs(np.stack(latents), np.stack(actions), np.array(episodes))


@pytest.fixture(scope="module")
def registered_tasks():
    """Gymnasium ids for make_robosuite on each task (evaluate() takes ids), removed afterwards."""
    ids = {}
    for task in TASKS:
        ids[task] = f"latent_gym_test/Robosuite{task}-v0"
        gym.register(ids[task], entry_point="latent_gym.third_party:make_robosuite",
                     kwargs={"env_name": task, "image_size": SIZE, "horizon": STEPS})  # fmt: skip
    yield ids
    for env_id in ids.values():
        del gym.registry[env_id]


@pytest.mark.parametrize("task", TASKS)
def test_latent_action_space_with_a_fitted_decoder_evaluates_in_a_vector_env(task, tiny_lam, registered_tasks, tmp_path):
    from latent_gym.decoders import DecoderConfig, FitConfig, fit_decoder
    from latent_gym.evaluation import evaluate, read_eval
    from latent_gym.wrappers import LatentActionSpace

    pairs = annotated_pairs(task, tiny_lam)
    config = DecoderConfig(tiny_lam.latent_dim, 7, kind="mlp", hidden_sizes=(16,))
    decoder, _ = fit_decoder(config, pairs.subset(pairs.episode == 0), pairs.subset(pairs.episode == 1),
                             FitConfig(steps=20, batch_size=4, seed=0), progress=False)  # fmt: skip

    env = LatentActionSpace(make_robosuite(task, image_size=SIZE, horizon=STEPS), decoder)
    assert env.action_space == gym.spaces.Box(-1, 1, (tiny_lam.latent_dim,), np.float32)
    env.reset(seed=0)
    info = env.step(env.action_space.sample())[-1]
    assert env.physical_action_space.contains(info["physical_action"])
    env.close()

    # The agent acts from each frame alone, so an episode depends only on its seed: 2 sub-envs give
    # what 1 gives.
    agent = PixelMeanAgent(action_dim=tiny_lam.latent_dim)
    run = partial(evaluate, agent, registered_tasks[task], episodes=3, vectorization_mode="sync", show_progress=False,
                  wrappers=[partial(LatentActionSpace, decoder=decoder)])  # fmt: skip
    paired, alone = run(num_envs=2, out=tmp_path), run(num_envs=1)
    assert [(e.seed, e.length, e.sum_reward) for e in paired.episodes] == [
        (e.seed, e.length, e.sum_reward) for e in alone.episodes
    ]
    assert all(e.length == STEPS for e in paired.episodes)
    assert read_eval(tmp_path).aggregated["n_episodes"] == 3


@pytest.mark.parametrize("task", TASKS)
def test_vector_wrappers_batch_the_lam_as_the_single_env_does(task, tiny_lam):
    from latent_gym.wrappers import AnnotateLatentActions, vector

    envs = vector.ScoreLatentActions(
        vector.AnnotateLatentActions(gym.vector.SyncVectorEnv([partial(make_third_party_env, "robosuite", image_size=SIZE, env_name=task,
                                                                       horizon=STEPS)] * 2), tiny_lam),
        tiny_lam,
    )  # fmt: skip
    single = AnnotateLatentActions(make_robosuite(task, image_size=SIZE, horizon=STEPS), tiny_lam)
    try:
        envs.reset(seed=[7, 8])
        single.reset(seed=8)
        for action in fixed_actions(single):
            _, _, _, _, infos = envs.step(np.stack([action, action]))
            single_info = single.step(action)[-1]
            assert infos["latent_action"].shape == (2, tiny_lam.latent_dim)
            np.testing.assert_allclose(infos["latent_action"][1], single_info["latent_action"], rtol=1e-5, atol=1e-6)
        assert not np.allclose(infos["latent_action"][0], infos["latent_action"][1]), "the sub-envs' scenes differ"
    finally:
        envs.close()
        single.close()


@pytest.mark.slow
def test_async_evaluation_makes_robosuite_in_spawned_workers(registered_tasks):
    from latent_gym.evaluation import evaluate

    agent = PixelMeanAgent(action_dim=7)
    run = partial(evaluate, agent, registered_tasks["Lift"], episodes=2, num_envs=2, show_progress=False)
    spawned, in_process = run(vectorization_mode="async"), run(vectorization_mode="sync")
    assert [(e.seed, e.length, e.sum_reward) for e in spawned.episodes] == [
        (e.seed, e.length, e.sum_reward) for e in in_process.episodes
    ]


@pytest.mark.parametrize("task", TASKS)
def test_frames_stay_right_when_other_renderers_draw_in_between(task):
    """A bare mujoco.Renderer (which restores nothing) and a latent_gym task draw between two frames."""
    import mujoco

    env = make_robosuite(task, image_size=SIZE)
    ours = gym.make("latent_gym/FrankaLiftCube-v0", image_size=SIZE)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><light pos='0 0 2'/><geom size='.2'/></worldbody></mujoco>")
    foreign = mujoco.Renderer(model, height=SIZE, width=SIZE)
    try:
        first = env.reset(seed=1)[0]["pixels"].copy()
        ours.reset(seed=0)
        foreign.update_scene(mujoco.MjData(model))
        foreign.render()
        again = env.reset(seed=1)[0]["pixels"]
        assert again.mean() > 10
        np.testing.assert_array_equal(again, first)
    finally:
        foreign.close()
        ours.close()
        env.close()


def test_an_env_left_open_exits_without_gl_errors():
    import subprocess
    import sys

    script = (
        "from latent_gym.third_party import make_robosuite\n"
        "env = make_robosuite('Lift', image_size=16)\n"
        "env.reset(seed=0)\n"
        "print('OK')\n"
    )
    result = subprocess.run([sys.executable, "-W", "ignore", "-c", script], capture_output=True, text=True, timeout=240)
    assert (result.returncode, result.stdout) == (0, "OK\n"), result.stderr[-3000:]
    assert "Exception ignored" not in result.stderr and "Traceback" not in result.stderr, result.stderr[-3000:]
