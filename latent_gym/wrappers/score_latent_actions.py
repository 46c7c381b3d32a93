"""Score a latent action model inside an env loop: the paper's proxy metrics, live.

For each transition the LAM infers z_t = IDM(o_t, o_t+1), predicts o_t+1 with its FDM and the
wrapper scores the SSIM gain and MSE gain of that prediction (see :mod:`latent_gym.metrics.gains`),
in batches off the step path by default (in a worker thread: ``background``), or at every step
(``per_step=True``).
At the end of an episode the gains are aggregated in ``info["lam_metrics"]`` (pooled, with the
per-pair mean and median beside it), the way ``RecordEpisodeStatistics`` reports returns. The
(z_t, a_t) pairs are kept so the linear and MLP action probes can be fitted and reported on
the pairs of held-out episodes, on request (:meth:`fit_probes`) or every ``probe_every``
episodes.

:class:`ScoreLatentActions` wraps a single env; its vector counterpart
:class:`latent_gym.wrappers.vector.ScoreLatentActions` batches the LAM across sub-envs.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorWrapper

from latent_gym.scoring import score_transitions
from latent_gym.wrappers._scoring import DeferredTransitions, ScoreBook, ScoreOptions
from latent_gym.wrappers.annotate_latent_actions import AnnotateLatentActions
from latent_gym.wrappers.transitions import (
    FrameSource,
    TransitionTracker,
    autoreset_mode,
    check_lam,
    reject_vector_env,
)


def _inner_annotator_latents(env, lam, source: FrameSource, annotator_type) -> bool:
    """True when an inner annotator runs the same LAM on the same frames: its
    ``info["latent_action"]`` can then be reused instead of calling the IDM twice."""
    while isinstance(env, (gym.Wrapper, VectorWrapper)):
        if isinstance(env, annotator_type) and env.lam is lam:
            inner = env.frame_source
            return (inner.kind, inner.pixels_key, inner.camera) == (source.kind, source.pixels_key, source.camera)
        env = env.env
    return False


class _Scoring:
    """What both score wrappers share: set-up, counters and the probes."""

    def _wrapper_name(self, vector: bool) -> str:
        return ("vector." if vector else "") + type(self).__name__

    def _set_up_scoring(self, env, lam, options: ScoreOptions, vector: bool) -> None:
        check_lam(lam, needs_fdm=True, wrapper=self._wrapper_name(vector))
        self.lam = lam
        self.frame_source = FrameSource(env, options.pixels_key, options.camera, vector=vector)
        num_envs, mode = (env.num_envs, autoreset_mode(env)) if vector else (1, None)
        self._tracker = TransitionTracker(self.frame_source, lam.image_size, num_envs, mode, wrapper=self._wrapper_name(vector))
        self._book = ScoreBook(num_envs, options)
        self.per_step = options.per_step
        self.background = options.background
        """True when deferred batches are scored in the worker thread (the default with deferred scoring)."""
        self._deferred = None if options.per_step else DeferredTransitions(lam, options)
        action_space = env.single_action_space if vector else env.action_space
        self._collects_actions = isinstance(action_space, spaces.Box)
        if vector:
            from latent_gym.wrappers.vector.annotate_latent_actions import AnnotateLatentActions as annotator
        else:
            annotator = AnnotateLatentActions
        self._reuse_latents = _inner_annotator_latents(env, lam, self.frame_source, annotator)

    @property
    def episode_count(self) -> int:
        """Finished episodes (over all sub-envs)."""
        return self._book.episode_count

    @property
    def metrics_queue(self) -> deque:
        """Summaries (``info["lam_metrics"]`` dicts) of the last finished episodes."""
        return self._book.metrics_queue

    @property
    def probe_pairs(self) -> int:
        """How many (z, a) pairs the probes would be fitted on (train + held-out)."""
        return len(self._book.pairs)

    def fit_probes(self) -> dict[str, float | int]:
        """Fit the linear and MLP probes on the collected pairs; held-out MSE of each."""
        if not self._collects_actions:
            raise ValueError(f"probes regress physical actions from a Box action space; this env's is {self.env.action_space}")
        self.flush()
        return self._book.fit_probes()

    def flush(self) -> None:
        """Score the transitions kept so far and record them now (episode ends, resets and
        :meth:`fit_probes` do this themselves; the wrapper overhead benchmark times it)."""
        if self._deferred is not None:
            self._deferred.flush(self._book)

    def _defer(self, valid: np.ndarray, obs_frames, next_frames, latents, actions) -> None:
        """Deferred scoring: keep the valid sub-envs' transitions, record what has been scored."""
        self._book.count(valid)
        self._deferred.add(np.flatnonzero(valid), self._book.episode_ids[valid], obs_frames, next_frames, latents, actions)
        self._deferred.collect(self._book)

    def _finish_episodes(self, done: np.ndarray) -> dict[int, dict]:
        self.flush()
        return self._book.finish(done)

    def close(self):
        """Stop the scoring thread, then close the env. Unscored transitions of an unfinished
        episode are dropped; an unclosed wrapper's thread ends at exit or garbage collection."""
        if self._deferred is not None:
            self._deferred.close()
        super().close()


class ScoreLatentActions(_Scoring, gym.Wrapper):
    """Report the LAM's SSIM gain and MSE gain per step, aggregates per episode, and probes.

    Args:
        env: an env that gives pixels (see :class:`AnnotateLatentActions`).
        lam: a latent action model with an FDM (``lam.can_predict``).
        **options: the fields of :class:`~latent_gym.wrappers._scoring.ScoreOptions`:
            ``probe_every`` (fit the probes every N finished episodes; default None, only on
            :meth:`fit_probes`), ``max_probe_pairs`` (100000), ``probe_val_fraction`` (0.2),
            ``probe_seed`` (0), ``buffer_length`` (100), ``pixels_key`` ("pixels"), ``camera``,
            and the scoring mode: ``per_step`` (False), ``batch_steps`` (64), ``background``
            (True when deferred), ``sample_fraction`` (1.0), ``sample_seed`` (0).

    By default scoring is deferred: the wrapper keeps the transitions' frames and scores them
    in batches of ``batch_steps`` and at every episode end, off the step path, in a worker thread
    that overlaps the next env steps (``background=False`` scores each batch inline instead, with
    identical results); step infos are the env's own (an inner AnnotateLatentActions still adds
    ``"latent_action"``, which is then reused). An error of the LAM in a batch is raised by a
    later step, at the latest by the episode's last. :meth:`close` stops the thread. With
    ``sample_fraction`` < 1 a seeded share of the steps is scored and the episode summary adds
    ``"sampled_steps"`` and 95% intervals ``"ssim_gain_interval"``, ``"mse_gain_interval"``.
    With ``per_step=True`` every step is scored as it happens and its info gets
    ``"latent_action"`` (as AnnotateLatentActions gives it) and
    ``"lam_step_metrics"`` = {"ssim_gain", "mse_gain", "ssim_copy_error", "mse_copy_error",
    "identical_frames"}; the gains are NaN when o_t == o_t+1, and the copy errors are their
    denominators (1 - SSIM(o_t, o_t+1), MSE(o_t, o_t+1)), for pooling over any set of steps.
    Both modes give the same ``"lam_metrics"``.
    The episode's last step gets ``"lam_metrics"`` = {"ssim_gain", "mse_gain" (pooled over the
    scored steps: summed numerators over summed denominators, the figure to lead with, as one
    near-static step cannot wreck it), "ssim_gain_mean", "ssim_gain_median", "ssim_gain_std"
    (the per-pair statistics, likewise for MSE), "steps", "scored_steps",
    "identical_frame_steps"} plus, on probe episodes, "linear_probe", "mlp_probe" (held-out
    MSE), "probe_train_pairs", "probe_held_out_pairs", "probe_held_out_episodes". The probes
    hold out whole episodes (the seeded episode split of ``latent-gym score``).
    A constant frame (every pixel equal) after frames that were not is warned about once
    (``ConstantFrameWarning``, naming the env): black frames are never data.
    For a ``gymnasium.vector.VectorEnv`` use :class:`latent_gym.wrappers.vector.ScoreLatentActions`.
    """

    def __init__(self, env: gym.Env, lam, **options):
        reject_vector_env(env, "ScoreLatentActions")
        gym.Wrapper.__init__(self, env)
        self._set_up_scoring(env, lam, ScoreOptions(**options), vector=False)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.flush()  # an episode cut short by reset(): its scored pairs still serve the probes
        self._tracker.reset(obs)
        self._book.clear(np.ones(1, dtype=bool))
        return obs, info

    def step(self, action):
        self._tracker.check_started()
        obs, reward, terminated, truncated, info = self.env.step(action)
        valid, obs_frames, next_frames, done = self._tracker.step(obs, terminated, truncated, info)
        given = np.asarray(info["latent_action"], dtype=np.float32)[None] if self._reuse_latents else None
        actions = np.asarray(action, dtype=np.float32).reshape(1, -1) if self._collects_actions else None
        if not self.per_step:
            self._defer(valid, obs_frames, next_frames, given, actions)
            if done[0]:
                info = {**info, "lam_metrics": self._finish_episodes(done)[0]}
            return obs, reward, terminated, truncated, info
        transitions = score_transitions(self.lam, obs_frames, next_frames, latents=given)
        self._book.count(valid)
        self._book.record(np.flatnonzero(valid), self._book.episode_ids[valid], transitions.gains, transitions.latents, actions)
        info = dict(info)
        info["latent_action"] = transitions.latents[0]
        info["lam_step_metrics"] = {
            **{key: float(values[0]) for key, values in transitions.gains._asdict().items()},
            "identical_frames": bool(np.isnan(transitions.gains.ssim_gain[0])),
        }
        if done[0]:
            info["lam_metrics"] = self._finish_episodes(done)[0]
        return obs, reward, terminated, truncated, info
