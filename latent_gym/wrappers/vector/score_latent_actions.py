"""Vector :class:`ScoreLatentActions`: the LAM batched across sub-envs (and, deferred, across steps)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from latent_gym.metrics import PairGains
from latent_gym.scoring import score_transitions
from latent_gym.wrappers._scoring import ScoreOptions
from latent_gym.wrappers.score_latent_actions import _Scoring
from latent_gym.wrappers.transitions import masked_array, reset_mask


class ScoreLatentActions(_Scoring, VectorWrapper):
    """:class:`latent_gym.wrappers.ScoreLatentActions` for vector envs, batching the LAM across sub-envs.

    Same arguments and the same default mode (deferred, in a worker thread). Per step, ``info["lam_step_metrics"]`` holds (num_envs,) arrays and
    ``info["_lam_step_metrics"]`` marks the sub-envs that made a real transition (the reset
    step after a done under ``AutoresetMode.NEXT_STEP`` is not one and is never scored).
    ``info["lam_metrics"]`` holds (num_envs,) arrays for the sub-envs whose episode ended,
    marked by ``info["_lam_metrics"]``. Masked-out entries are 0, as in Gymnasium's vector
    infos. Probe keys appear only on steps where a probe episode ended.
    """

    def __init__(self, env: gym.vector.VectorEnv, lam, **options):
        VectorWrapper.__init__(self, env)
        self._set_up_scoring(env, lam, ScoreOptions(**options), vector=True)

    def reset(self, *, seed=None, options: dict | None = None):
        mask = reset_mask(options, self.num_envs)
        obs, info = self.env.reset(seed=seed, options=options)
        self.flush()
        self._tracker.reset(obs, mask)
        self._book.clear(mask)
        return obs, info

    def step(self, actions):
        self._tracker.check_started()
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        valid, obs_frames, next_frames, done = self._tracker.step(obs, terminations, truncations, infos)
        infos = dict(infos)
        latent_dim = int(self.lam.latent_dim)
        given = np.asarray(infos["latent_action"], dtype=np.float32)[valid] if self._reuse_latents and valid.any() else None
        batch_actions = (
            np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)[valid] if self._collects_actions else None
        )
        if not self.per_step:
            self._defer(valid, obs_frames, next_frames, given, batch_actions)
            if done.any():
                infos["lam_metrics"], infos["_lam_metrics"] = self._episode_infos(self._finish_episodes(done))
            return obs, rewards, terminations, truncations, infos
        if valid.any():
            transitions = score_transitions(self.lam, obs_frames, next_frames, latents=given)
            self._book.count(valid)
            self._book.record(
                np.flatnonzero(valid), self._book.episode_ids[valid], transitions.gains, transitions.latents, batch_actions
            )
            latents, gains = transitions.latents, transitions.gains
        else:
            latents, gains = np.zeros((0, latent_dim), np.float32), PairGains(*(np.zeros(0) for _ in PairGains._fields))
        infos["latent_action"] = masked_array(latents, valid, (latent_dim,), np.float32)
        infos["_latent_action"] = valid
        infos["lam_step_metrics"] = {
            **{key: masked_array(values, valid) for key, values in gains._asdict().items()},
            "identical_frames": masked_array(np.isnan(gains.ssim_gain), valid, dtype=bool),
        }
        infos["_lam_step_metrics"] = valid
        if done.any():
            infos["lam_metrics"], infos["_lam_metrics"] = self._episode_infos(self._finish_episodes(done))
        return obs, rewards, terminations, truncations, infos

    def _episode_infos(self, summaries: dict[int, dict]) -> tuple[dict, np.ndarray]:
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[list(summaries)] = True
        keys = dict.fromkeys(key for summary in summaries.values() for key in summary)
        arrays = {}
        for key in keys:
            present = [index for index, summary in summaries.items() if key in summary]
            values = np.array([summaries[index][key] for index in present])
            arrays[key] = np.zeros(self.num_envs, dtype=values.dtype)
            arrays[key][present] = values
        return arrays, mask
