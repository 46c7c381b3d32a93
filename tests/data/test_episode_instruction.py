"""The instruction of every recorded episode lands in its metadata (latent_gym.json and Minari's)."""

import json

import gymnasium as gym
import numpy as np

import latent_gym  # noqa: F401  (registers the ids)
from latent_gym.data.minari_io import EPISODE_FILE, METADATA_FILE, episode_info, episode_sources
from latent_gym.wrappers.record_frame_pairs import RecordFramePairs


def test_recorded_episodes_carry_their_instruction(tmp_path):
    # language=2 rewords the instruction per seed: each episode must keep its own.
    env = RecordFramePairs(gym.make("latent_gym/FrankaLiftCube-v0", image_size=32, language=2, max_episode_steps=3), tmp_path)
    said = {}
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        said[seed] = info["instruction"]
        while True:
            *_, terminated, truncated, _ = env.step(np.zeros(7, np.float32))
            if terminated or truncated:
                break
    env.close()
    assert said[0] and said[0] != said[1]
    sources = episode_sources(tmp_path)
    assert sorted(s.seed for s in sources) == [0, 1]
    for source in sources:
        assert episode_info(source.path).instruction == said[source.seed]
        assert json.loads((source.path / EPISODE_FILE).read_text())["instruction"] == said[source.seed]
        assert json.loads((source.path / METADATA_FILE).read_text())["latent_gym"]["instruction"] == said[source.seed]
