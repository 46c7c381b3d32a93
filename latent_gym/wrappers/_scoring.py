"""Bookkeeping of ScoreLatentActions: per-episode gain aggregates and the (z, a) probe pairs."""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as wait_for
from dataclasses import dataclass

import numpy as np

from latent_gym.data.frame_pairs import split_episodes
from latent_gym.metrics import PairGains, fit_probes, gain_aggregates
from latent_gym.metrics.gains import pooled_gain_interval


class EpisodeScores:
    """Per-transition gains, and their denominators, of one running episode."""

    def __init__(self):
        self.columns: tuple[list[float], ...] = tuple([] for _ in PairGains._fields)

    def add(self, gains: tuple[float, float, float, float]) -> None:
        """One step's (ssim_gain, mse_gain, ssim_copy_error, mse_copy_error)."""
        for column, value in zip(self.columns, gains):
            column.append(float(value))

    def clear(self) -> None:
        for column in self.columns:
            column.clear()

    def summary(self, steps: int | None = None, sampled_fraction: float = 1.0) -> dict[str, float | int]:
        """The pooled gains (``ssim_gain``, ``mse_gain``), their per-pair mean, median and std,
        and the step counts, the identical-frame steps counted and excluded.

        Both gains are undefined at exactly the steps where o_t == o_t+1, so one count serves.
        ``steps``: the episode's steps when only a ``sampled_fraction`` of them were scored; the
        summary then adds ``sampled_steps`` and 95% intervals ``ssim_gain_interval`` and
        ``mse_gain_interval`` of the pooled gains.
        """
        gains = PairGains(*(np.asarray(column, dtype=np.float64) for column in self.columns))
        aggregates = gain_aggregates(gains)
        scored, excluded = aggregates.pop("scored"), aggregates.pop("excluded")
        summary = {
            **aggregates,
            "steps": len(self.columns[0]) if steps is None else steps,
            "scored_steps": scored,
            "identical_frame_steps": excluded,
        }
        if sampled_fraction < 1.0:
            summary["sampled_steps"] = len(self.columns[0])
            summary["ssim_gain_interval"] = pooled_gain_interval(gains.ssim_gain, gains.ssim_copy_error, sampled_fraction)
            summary["mse_gain_interval"] = pooled_gain_interval(gains.mse_gain, gains.mse_copy_error, sampled_fraction)
        return summary


class ProbePairs:
    """The last ``max_pairs`` (latent action, physical action) pairs with the episode of each,
    for the probe metrics."""

    def __init__(self, max_pairs: int):
        self.latents: deque[np.ndarray] = deque(maxlen=max_pairs)
        self.actions: deque[np.ndarray] = deque(maxlen=max_pairs)
        self.episodes: deque[int] = deque(maxlen=max_pairs)

    def __len__(self) -> int:
        return len(self.latents)

    @property
    def episode_count(self) -> int:
        """Episodes (or the kept parts of them) the pairs come from."""
        return len(set(self.episodes))

    def add(self, latents: np.ndarray, actions: np.ndarray, episodes: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32).reshape(len(latents), -1)
        self.latents.extend(np.asarray(latents, dtype=np.float32))
        self.actions.extend(actions)
        self.episodes.extend(int(episode) for episode in episodes)

    def fit(self, val_fraction: float, seed: int) -> dict[str, float | int]:
        """Fit both probes on the pairs of some episodes; report MSE on the other episodes'.

        Whole episodes are held out, with the seeded episode splitter of ``latent-gym score``
        and ``train-lam`` (:func:`latent_gym.data.split_episodes`): neighbouring steps of one
        episode are nearly the same pair, and on both sides of a split they would let the
        probes score on what they were fitted on.
        """
        if len(self) < 2:
            raise ValueError(f"probes need at least 2 collected (z, a) pairs, have {len(self)}: step the env first")
        episode_ids = np.fromiter(self.episodes, dtype=np.int64, count=len(self))
        episodes = np.unique(episode_ids)
        if len(episodes) < 2:
            raise ValueError(
                f"probes hold out whole episodes, so they need (z, a) pairs of at least 2 episodes; the "
                f"{len(self)} pairs collected come from {len(episodes)}: run more episodes first"
            )
        latents, actions = np.stack(self.latents), np.stack(self.actions)
        if not np.isfinite(actions).all():
            raise ValueError("the collected physical actions contain NaN or infinite values")
        _, val_episodes = split_episodes(len(episodes), val_fraction, seed)
        held_out = np.isin(episode_ids, episodes[val_episodes])
        train, val = ~held_out, held_out
        results: dict[str, float | int] = dict(fit_probes(latents[train], actions[train], latents[val], actions[val], seed=seed))
        results["probe_train_pairs"] = int(train.sum())
        results["probe_held_out_pairs"] = int(val.sum())
        results["probe_held_out_episodes"] = int(len(val_episodes))
        return results


@dataclass(frozen=True)
class ScoreOptions:
    """Keyword options of ScoreLatentActions (single-env and vector)."""

    probe_every: int | None = None
    """Fit the probes every this many finished episodes and add them to that episode's
    ``info["lam_metrics"]``; None: only when ``fit_probes()`` is called."""
    max_probe_pairs: int = 100_000
    """Most recent (z, a) pairs kept for the probes."""
    probe_val_fraction: float = 0.2
    """Share of the episodes whose pairs are held out to report the probes on (a seeded split
    by episode, the one ``latent-gym score`` uses; at least one episode on each side)."""
    probe_seed: int = 0
    """Seed of the held-out episode split and of the probes' initialization and batches."""
    buffer_length: int = 100
    """Finished-episode summaries kept in ``metrics_queue``."""
    pixels_key: str = "pixels"
    """Observation key holding the frames."""
    camera: str | None = None
    """With several cameras under ``pixels_key``, the one the LAM reads."""
    per_step: bool = False
    """Score every step as it happens and report ``info["lam_step_metrics"]`` (and
    ``info["latent_action"]``) on it. False (the default): keep the frames and score them in
    batches of ``batch_steps`` or at episode end, off the step path; ``info["lam_metrics"]`` at
    episode end is the same."""
    batch_steps: int = 64
    """Deferred scoring: score the kept transitions once this many are waiting (and at every
    episode end)."""
    background: bool | None = None
    """Deferred scoring: run the batches in a worker thread, overlapping the next env steps
    (torch releases the GIL while it computes); episode ends wait for it. False scores each batch
    inline, in the step that fills it. None (the default) means True when deferred and False with
    ``per_step``. Both give identical metrics: the batches are the same and are recorded in order."""
    sample_fraction: float = 1.0
    """Deferred scoring: score a seeded random share of the steps (1.0: all). Episode summaries
    then carry a 95% interval of the pooled gains from the sampling."""
    sample_seed: int = 0
    """Seed of the step sampling."""

    def __post_init__(self):
        if self.probe_every is not None and (not isinstance(self.probe_every, (int, np.integer)) or self.probe_every < 1):
            raise ValueError(f"probe_every must be None or a positive number of episodes, got {self.probe_every!r}")
        if not isinstance(self.max_probe_pairs, (int, np.integer)) or self.max_probe_pairs < 2:
            raise ValueError(f"max_probe_pairs must be an integer >= 2, got {self.max_probe_pairs!r}")
        if not 0 < self.probe_val_fraction < 1:
            raise ValueError(f"probe_val_fraction must be in (0, 1), got {self.probe_val_fraction!r}")
        if not isinstance(self.buffer_length, (int, np.integer)) or self.buffer_length < 1:
            raise ValueError(f"buffer_length must be a positive integer, got {self.buffer_length!r}")
        if isinstance(self.batch_steps, bool) or not isinstance(self.batch_steps, (int, np.integer)) or self.batch_steps < 1:
            raise ValueError(f"batch_steps must be a positive integer, got {self.batch_steps!r}")
        if not (isinstance(self.sample_fraction, (int, float)) and 0 < self.sample_fraction <= 1):
            raise ValueError(f"sample_fraction must be in (0, 1], got {self.sample_fraction!r}")
        if self.background is not None and not isinstance(self.background, (bool, np.bool_)):
            raise ValueError(f"background must be True, False or None (the default), got {self.background!r}")
        if self.per_step and (self.sample_fraction < 1 or self.background):
            raise ValueError(
                "sample_fraction and background are options of deferred scoring; per_step=True scores every step inline"
            )
        # Frozen: resolve the default once, so readers see the mode in use.
        object.__setattr__(self, "background", (not self.per_step) if self.background is None else bool(self.background))


class ScoreBook:
    """All that ScoreLatentActions keeps across steps, for one or ``num_envs`` sub-envs."""

    def __init__(self, num_envs: int, options: ScoreOptions):
        self.probe_every, self.probe_val_fraction, self.probe_seed = (
            options.probe_every,
            options.probe_val_fraction,
            options.probe_seed,
        )
        self.episodes = [EpisodeScores() for _ in range(num_envs)]
        self.steps = np.zeros(num_envs, dtype=np.int64)
        """Real transitions of each sub-env's running episode (scored or, when sampling, not)."""
        self.sample_fraction = options.sample_fraction
        self.pairs = ProbePairs(options.max_probe_pairs)
        self.episode_count = 0
        # An id per running episode of each sub-env, new at every reset and done: the probes
        # split the (z, a) pairs by it.
        self.episode_ids = np.arange(num_envs)
        self._next_episode_id = num_envs
        self.metrics_queue: deque[dict] = deque(maxlen=options.buffer_length)
        """Summaries of the last ``buffer_length`` finished episodes (like RecordEpisodeStatistics)."""

    def _new_episodes(self, mask: np.ndarray) -> None:
        indices = np.flatnonzero(mask)
        self.episode_ids[indices] = self._next_episode_id + np.arange(len(indices))
        self._next_episode_id += len(indices)

    def clear(self, mask: np.ndarray) -> None:
        """The sub-envs in ``mask`` were reset: they start new episodes."""
        for index in np.flatnonzero(mask):
            self.episodes[index].clear()
        self.steps[mask] = 0
        self._new_episodes(mask)

    def count(self, valid: np.ndarray) -> None:
        """The ``valid`` sub-envs made one real transition each."""
        self.steps[valid] += 1

    def record(
        self, env_indices: np.ndarray, episode_ids: np.ndarray, gains: PairGains, latents: np.ndarray, actions: np.ndarray | None
    ) -> None:
        """Gains, latents and actions of scored steps: step k was made by sub-env
        ``env_indices[k]`` in its episode ``episode_ids[k]`` (still running: its gains join it)."""
        for index, step_gains in zip(env_indices, zip(*gains)):
            self.episodes[int(index)].add(step_gains)
        if actions is not None:
            self.pairs.add(latents, actions, episode_ids)

    def finish(self, done: np.ndarray) -> dict[int, dict]:
        """Close the episodes of the ``done`` sub-envs; their summaries by sub-env index.

        With ``probe_every`` set, every probe_every-th finished episode also carries the probe
        metrics fitted on all pairs collected so far, once they come from 2 episodes or more.
        """
        summaries = {}
        for index in np.flatnonzero(done):
            summary = self.episodes[index].summary(int(self.steps[index]), self.sample_fraction)
            self.episode_count += 1
            if self.probe_every and self.episode_count % self.probe_every == 0 and self.pairs.episode_count >= 2:
                summary.update(self.fit_probes())
            self.metrics_queue.append(summary)
            self.episodes[index].clear()
            summaries[int(index)] = summary
        self.steps[done] = 0
        self._new_episodes(done)
        return summaries

    def fit_probes(self) -> dict[str, float | int]:
        return self.pairs.fit(self.probe_val_fraction, self.probe_seed)


class DeferredTransitions:
    """Transitions kept to be scored later, in batches (``ScoreOptions.per_step`` False).

    Frames are kept at the LAM's image size; a batch is scored once ``batch_steps`` wait, and
    whatever waits when :meth:`flush` is called (episode ends, resets, probe fits), in a worker
    thread with ``background``. Results go into the :class:`ScoreBook` by sub-env and episode id,
    in the order the batches were made, so they land in the episode that made them and both modes
    give the same numbers.

    The worker is a ``ThreadPoolExecutor`` thread, not a daemon: at interpreter exit Python joins
    it (after its batch in flight) before finalizing, where a daemon thread would be stopped
    inside torch. Its thread starts with the first batch and ends at :meth:`close`, or once this
    object is garbage-collected. At most one batch is in flight: the step that fills the next one
    waits for it, which bounds the memory kept and the wait at exit, and costs no throughput (the
    worker is then the bottleneck anyway).
    """

    def __init__(self, lam, options: ScoreOptions):
        self.lam, self.batch_steps, self.sample_fraction = lam, options.batch_steps, options.sample_fraction
        self.rng = np.random.default_rng(options.sample_seed)
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="score-latent-actions") if options.background else None
        self._waiting: list[tuple[np.ndarray, ...]] = []
        self._waiting_count = 0
        self._running: deque = deque()

    def add(
        self,
        env_indices: np.ndarray,
        episode_ids: np.ndarray,
        obs_frames: np.ndarray,
        next_frames: np.ndarray,
        latents: np.ndarray | None,
        actions: np.ndarray | None,
    ) -> None:
        """One step's transitions (row k made by sub-env ``env_indices[k]``); a seeded share when sampling."""
        keep = slice(None) if self.sample_fraction >= 1 else self.rng.random(len(env_indices)) < self.sample_fraction
        part = tuple(
            None if values is None else np.array(values[keep], copy=True)
            for values in (env_indices, episode_ids, obs_frames, next_frames, latents, actions)
        )
        if len(part[0]):
            self._waiting.append(part)
            self._waiting_count += len(part[0])
        if self._waiting_count >= self.batch_steps:
            self._submit()

    def _submit(self) -> None:
        if not self._waiting:
            return
        columns = list(zip(*self._waiting))
        env_indices, episode_ids, obs, following, latents, actions = (
            None if column[0] is None else np.concatenate(column) for column in columns
        )
        self._waiting, self._waiting_count = [], 0
        from latent_gym.scoring import score_transitions

        if self._executor is None:
            result = score_transitions(self.lam, obs, following, latents=latents)
        else:
            if self._running:
                wait_for([self._running[-1][0]])  # one batch in flight (its error, if any, is raised by collect)
            result = self._executor.submit(score_transitions, self.lam, obs, following, latents=latents)
        self._running.append((result, env_indices, episode_ids, actions))

    def collect(self, book: ScoreBook, wait: bool = False) -> None:
        """Record the finished batches into ``book`` (all of them, waiting, with ``wait``)."""
        while self._running:
            result, env_indices, episode_ids, actions = self._running[0]
            if isinstance(result, Future) and not (wait or result.done()):  # a background batch still running
                return
            self._running.popleft()  # before result(): a failed batch raises once, not at every later step
            if isinstance(result, Future):
                result = result.result()
            book.record(env_indices, episode_ids, result.gains, result.latents, actions)

    def flush(self, book: ScoreBook) -> None:
        """Score everything waiting and record it (call before an episode's summary or a reset)."""
        self._submit()
        self.collect(book, wait=True)

    def close(self) -> None:
        """Stop the worker thread (waiting for a batch it is running); what is not recorded yet is dropped."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
        self._waiting, self._waiting_count = [], 0
        self._running.clear()
