import gymnasium as gym
import numpy as np
import pytest

from fakes import ENV_ID, FakePixelEnv
from latent_gym.data import load_episodes
from latent_gym.wrappers import RecordFramePairs


def plain_rollout(env, seed, actions_for):
    """Frames, actions and flags of one episode, as the env itself returns them."""
    obs, info = env.reset(seed=seed)
    frames, actions, rewards, success = [obs["pixels"].copy()], [], [], []
    for t in range(100):
        action = actions_for(t)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs["pixels"].copy())
        actions.append(action)
        rewards.append(reward)
        success.append(info["is_success"])
        if terminated or truncated:
            break
    return np.stack(frames), np.stack(actions), np.array(rewards), np.array(success)


def fixed_actions(t):
    return np.array([np.sin(t), np.cos(t)], dtype=np.float32) * 0.9


def test_round_trip_is_bit_identical(tmp_path):
    expected = [plain_rollout(FakePixelEnv(), seed, fixed_actions) for seed in (5, 6)]
    env = RecordFramePairs(FakePixelEnv(), tmp_path, task_id="fake-task")
    recorded_frames = [plain_rollout(env, seed, fixed_actions)[0] for seed in (5, 6)]
    env.close()
    episodes = load_episodes(tmp_path)
    assert [e["seed"] for e in episodes] == [5, 6]
    for episode, frames, (want_frames, want_actions, want_rewards, want_success) in zip(episodes, recorded_frames, expected):
        assert episode["pixels"].dtype == np.uint8
        np.testing.assert_array_equal(episode["pixels"], want_frames)
        np.testing.assert_array_equal(episode["pixels"], frames)
        np.testing.assert_array_equal(episode["actions"], want_actions)
        np.testing.assert_allclose(episode["rewards"], want_rewards)
        np.testing.assert_array_equal(episode["is_success"], want_success)
        assert episode["terminations"][-1] and episode["task_id"] == "fake-task" and episode["camera"] == "pixels"


def test_episodes_open_as_minari_datasets(tmp_path):
    import minari

    env = RecordFramePairs(FakePixelEnv(), tmp_path)
    frames = plain_rollout(env, 1, fixed_actions)[0]
    dataset = minari.MinariDataset(env.last_episode_dir)
    episode = next(dataset.iterate_episodes())
    np.testing.assert_array_equal(episode.observations["pixels"], frames)
    assert dataset.storage.metadata["jpeg_encoding"] is False


@pytest.mark.parametrize("obs_type, key", [("pixels_state", "state"), ("pixels_agent_pos", "agent_pos")])
def test_state_is_recorded_with_pixels(tmp_path, obs_type, key):
    env = RecordFramePairs(FakePixelEnv(obs_type=obs_type), tmp_path)
    obs, _ = env.reset(seed=0)
    states = [obs[key]]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        states.append(obs[key])
        done = terminated or truncated
    np.testing.assert_allclose(load_episodes(tmp_path)[0]["state"], np.stack(states))


def test_chosen_camera_of_a_multi_camera_observation(tmp_path):
    env = RecordFramePairs(FakePixelEnv(cameras=("front", "top")), tmp_path, camera="top")
    obs, _ = env.reset(seed=2)
    env.step(np.zeros(2, np.float32))
    env.reset()  # cuts the episode short: saved as truncated
    episode = load_episodes(tmp_path)[0]
    np.testing.assert_array_equal(episode["pixels"][0], obs["pixels"]["top"])
    assert episode["camera"] == "top" and episode["truncations"][-1]
    with pytest.raises(ValueError, match="'side' is not among the observed cameras"):
        RecordFramePairs(FakePixelEnv(cameras=("front", "top")), tmp_path, camera="side")


def test_render_mode_frames_and_resizing(tmp_path):
    env = RecordFramePairs(FakePixelEnv(obs_type="state", render_mode="rgb_array"), tmp_path, image_size=16)
    env.reset(seed=3)
    first = env.env.render()
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.ones(2, np.float32))
        done = terminated or truncated
    episode = load_episodes(tmp_path)[0]
    assert episode["pixels"].shape[1:] == (16, 16, 3)
    # Area resize of the rendered 32x32 frame: each output pixel is the mean of a 2x2 block.
    np.testing.assert_allclose(episode["pixels"][0], first.reshape(16, 2, 16, 2, 3).mean((1, 3)), atol=1)


def test_env_without_pixels_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="needs pixel observations .* or render_mode='rgb_array'"):
        RecordFramePairs(FakePixelEnv(obs_type="state"), tmp_path)
    with pytest.raises(TypeError, match="wrap each sub-env"):
        RecordFramePairs(gym.vector.SyncVectorEnv([FakePixelEnv]), tmp_path)


def test_unfinished_episode_is_dropped_at_close(tmp_path):
    env = RecordFramePairs(FakePixelEnv(min_length=50, max_length=50), tmp_path)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    env.close()
    assert not (tmp_path / "episodes").exists() or not any((tmp_path / "episodes").iterdir())


@pytest.mark.parametrize("vector_class", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_env_records_no_reset_transition(tmp_path, vector_class):
    num_envs, steps = 2, 14

    def actions_for(t):
        return np.stack([fixed_actions(t), -fixed_actions(t)])

    def make(i):
        return lambda: RecordFramePairs(gym.make(ENV_ID), tmp_path / f"env{i}")

    vector_env = vector_class([make(i) for i in range(num_envs)], autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
    vector_env.reset(seed=10)
    for t in range(steps):
        vector_env.step(actions_for(t))
    vector_env.close()

    for i in range(num_envs):
        # The same sub-env in a plain loop: reset(seed) once, then unseeded resets, and the vector
        # step after each episode end consumed by the autoreset (its action is ignored).
        env = gym.make(ENV_ID)
        expected, t, seed = [], 0, 10 + i
        while True:
            obs, _ = env.reset(seed=seed)
            seed = None
            frames, actions = [obs["pixels"]], []
            while t < steps:
                obs, _, terminated, truncated, _ = env.step(actions_for(t)[i])
                frames.append(obs["pixels"])
                actions.append(actions_for(t)[i])
                t += 1
                if terminated or truncated:
                    expected.append((np.stack(frames), np.stack(actions)))
                    t += 1  # the autoreset step
                    break
            if t >= steps:
                break
        recorded = load_episodes(tmp_path / f"env{i}")
        assert len(expected) >= 2
        assert [len(e["actions"]) for e in recorded] == [len(a) for _, a in expected]
        for episode, (frames, actions) in zip(recorded, expected):
            np.testing.assert_array_equal(episode["pixels"], frames)
            np.testing.assert_array_equal(episode["actions"], actions)


def test_sub_envs_may_share_one_folder(tmp_path):
    vector_env = gym.vector.SyncVectorEnv([lambda: RecordFramePairs(gym.make(ENV_ID), tmp_path) for _ in range(3)])
    vector_env.reset(seed=20)
    finished = 0
    for t in range(12):
        _, _, terminated, truncated, _ = vector_env.step(np.stack([fixed_actions(t)] * 3))
        finished += int(np.sum(terminated | truncated))
    vector_env.close()
    episodes = load_episodes(tmp_path)
    assert len(episodes) == finished > 3
    assert [e["seed"] for e in episodes[:3]] == [20, 21, 22]  # seeded first, the unseeded autoresets after
    assert all(e["seed"] is None for e in episodes[3:])


def test_a_frame_gone_black_is_warned_about_once_naming_the_env(tmp_path):
    from fakes import BLACKOUT_ENV_ID
    from latent_gym.wrappers._constant_frames import ConstantFrameWarning

    env = RecordFramePairs(gym.make(BLACKOUT_ENV_ID, black_after=2, episode_length=6), tmp_path / "rec")
    env.reset(seed=0)
    with pytest.warns(ConstantFrameWarning, match=f"RecordFramePairs: env {BLACKOUT_ENV_ID} .*constant frame") as caught:
        for _ in range(6):
            env.step(np.full(2, 0.5, np.float32))
        env.reset(seed=1)
        env.step(np.full(2, 0.5, np.float32))
    assert sum(issubclass(warning.category, ConstantFrameWarning) for warning in caught) == 1
    env.close()
