import gymnasium as gym
import numpy as np
import pytest

from fakes import ENV_ID, FakePixelEnv
from latent_gym.data import CollectConfig, collect, load_episodes
from latent_gym.data.policies import RandomPolicy


def test_random_policy_is_seeded_per_episode():
    space = gym.spaces.Box(-1, 1, (3,), np.float32)
    first, second, other = RandomPolicy(space, 4), RandomPolicy(space, 4), RandomPolicy(space, 5)
    a = [first(None) for _ in range(3)]
    np.testing.assert_array_equal(a, [second(None) for _ in range(3)])
    assert not np.array_equal(a, [other(None) for _ in range(3)])


def test_env_without_expert_suggests_random(tmp_path, monkeypatch):
    monkeypatch.delattr(FakePixelEnv, "make_expert")
    with pytest.raises(ValueError, match="has no scripted expert.*use --policy random"):
        collect(CollectConfig(env_id=ENV_ID, out=str(tmp_path / "rec"), episodes=1, image_size=32, show_progress=False))


def test_metaworld_mt1_expert_is_upright_and_deterministic(tmp_path):
    pytest.importorskip("metaworld")
    settings = dict(
        env_id="Meta-World/MT1", task="pick-place-v3", policy="expert", noise=0.1, image_size=32, max_steps=3, show_progress=False
    )
    collect(CollectConfig(out=str(tmp_path / "a"), episodes=2, **settings))
    collect(CollectConfig(out=str(tmp_path / "b"), episodes=1, **settings))
    a, b = load_episodes(tmp_path / "a"), load_episodes(tmp_path / "b")
    assert [len(e["actions"]) for e in a] == [3, 3]
    assert a[0]["task_id"] == "pick-place-v3" and a[0]["camera"] == "corner" and a[0]["actions"].shape == (3, 4)
    np.testing.assert_array_equal(a[0]["pixels"], b[0]["pixels"])
    assert not np.array_equal(a[0]["pixels"][0], a[1]["pixels"][0])  # another task variation
    # Upright: the plain back wall fills the top rows, the table and robot the bottom ones.
    frame = a[0]["pixels"][0].astype(float)
    assert frame[:4].std() < frame[-4:].std()


def test_real_franka_task_records_reproducibly(tmp_path):
    import latent_gym  # noqa: F401  (registers the task ids)

    if "latent_gym/FrankaLiftCube-v0" not in gym.registry:
        pytest.skip("latent_gym/FrankaLiftCube-v0 is not registered yet")
    settings = dict(
        env_id="latent_gym/FrankaLiftCube-v0", policy="expert", noise=0.3, image_size=32, max_steps=6, show_progress=False
    )
    collect(CollectConfig(out=str(tmp_path / "a"), episodes=2, **settings))
    collect(CollectConfig(out=str(tmp_path / "b"), episodes=1, **settings))
    a, b = load_episodes(tmp_path / "a"), load_episodes(tmp_path / "b")
    assert a[0]["pixels"].shape[1:] == (32, 32, 3) and a[0]["actions"].shape[1] == 7
    # The expert's noise is seeded per episode: a rerun reproduces the episode exactly.
    np.testing.assert_array_equal(a[0]["actions"], b[0]["actions"])
    np.testing.assert_array_equal(a[0]["pixels"], b[0]["pixels"])
    assert not np.array_equal(a[0]["actions"], a[1]["actions"])
