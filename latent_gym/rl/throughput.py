"""How fast PPO's training env steps, without learning: the env-only rate beside a run's training rate."""

from __future__ import annotations

import time

import numpy as np

from latent_gym.config_checks import check_int
from latent_gym.rl.ppo import PPOConfig, make_training_env


def training_env_throughput(task_id: str, config: PPOConfig, decoder=None, steps: int = 4000, basis=None) -> dict[str, float]:
    """Env steps/s of the training vector env (VecNormalize, ``config.num_envs`` sub-envs) under
    about ``steps`` uniform random actions, and the share of that time spent decoding (the
    decoder, behind ``basis`` if given, timed alone on the same batches; 0 without one).

    The physics of decoded actions differs from that of uniform physical ones (a random latent
    decodes to a purposeful-looking motion), so the raw rates of the two spaces differ for that
    reason too.
    """
    check_int("steps", steps)
    envs = make_training_env(task_id, config, 0, decoder, basis)
    rng = np.random.default_rng(0)
    envs.reset()
    rounds = max(1, steps // config.num_envs)
    batches = rng.uniform(-1, 1, (rounds, config.num_envs, envs.action_space.shape[0])).astype(np.float32)
    env_steps, started = 0, time.perf_counter()
    for actions in batches:
        *_, infos = envs.step(actions)
        env_steps += sum(info.get("held_steps", 1) for info in infos)  # a held action is several env steps
    seconds = time.perf_counter() - started
    envs.close()
    decode_seconds = 0.0
    if decoder is not None:
        started = time.perf_counter()
        for actions in batches:
            decoder.decode(actions if basis is None else basis.unit_from_action(actions))
        decode_seconds = time.perf_counter() - started
    return {"steps_per_s": env_steps / seconds, "decode_share": decode_seconds / seconds}
