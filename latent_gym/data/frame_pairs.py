"""Frame-pair datasets for training latent action models from recorded episodes.

A sample is (o_t, o_t+k, a_t..a_t+k-1) with k from a set of offsets (the paper draws the
temporal stride from {1, 2, 3, 4, 5}). Every valid (episode, t, k) triple is one index, so any
sampler (shuffling, ``DistributedSampler``) draws k uniformly among the pairs that fit inside
their episode; pairs whose t+k would leave the episode do not exist. An action-free recording
(``collect --strip-actions``) gives frame pairs only: its items and transitions carry no actions.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from latent_gym.data.action_labels import sources_have_actions
from latent_gym.data.minari_io import EpisodeSource, episode_info, episode_sources, read_episodes

SPLITS = ("train", "val", "all")


def split_episodes(num_episodes: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of episode indices into (train, val), both sorted.

    ``round(val_fraction * n)`` episodes go to validation, at least one when ``val_fraction > 0``
    and at least one stays for training; a single episode goes to training.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction!r}")
    num_val = int(round(val_fraction * num_episodes))
    if val_fraction > 0:
        num_val = max(num_val, 1)
    num_val = min(num_val, max(num_episodes - 1, 0))
    order = np.random.default_rng(seed).permutation(num_episodes)
    return np.sort(order[num_val:]), np.sort(order[:num_val])


@dataclass(frozen=True)
class Transitions:
    """All consecutive (o_t, a_t, o_t+1) of some episodes, as arrays."""

    obs: np.ndarray
    """(N, H, W, 3) uint8 frames o_t."""
    actions: np.ndarray | None
    """(N, d_a) float32 actions a_t; None for an action-free recording."""
    next_obs: np.ndarray
    """(N, H, W, 3) uint8 frames o_t+1."""
    episode: np.ndarray
    """(N,) int64 index of each transition's episode within the split."""


class FramePairDataset(Dataset):
    """Frame pairs of one split of a recording, held in memory as uint8.

    Items are dicts of tensors: ``obs`` (H, W, 3) uint8 o_t, ``next_obs`` (H, W, 3) uint8
    o_t+k, ``actions`` (max(offsets), d_a) float32 a_t..a_t+k-1 zero-padded, ``offset`` int64 k,
    ``action`` (d_a,) float32 a_t; items of an action-free recording (:attr:`has_actions` False)
    have no ``actions`` and ``action``. Splits are by episode (seeded, see :func:`split_episodes`).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        offsets: Sequence[int] = (1, 2, 3, 4, 5),
        split: str = "train",
        val_fraction: float = 0.1,
        seed: int = 0,
    ):
        self.path = os.fspath(path)
        self.offsets = _check_offsets(offsets)
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        self.split = split
        all_sources = episode_sources(path)
        train, val = split_episodes(len(all_sources), val_fraction, seed)
        chosen = {"train": train, "val": val, "all": np.arange(len(all_sources))}[split]
        if len(chosen) == 0:
            raise ValueError(
                f"split {split!r} of {self.path} is empty: the dataset has {len(all_sources)} episode(s) and "
                f"val_fraction={val_fraction}; record more episodes or use split='all'"
            )
        self.sources: list[EpisodeSource] = [all_sources[i] for i in chosen]
        self.image_shape, self.action_dim = _common_shapes(self.sources)
        self.has_actions = sources_have_actions(self.sources, self.path)
        """Whether the episodes carry actions (False for an action-free recording)."""
        self.image_size = self.image_shape[0]
        self._load()
        self._index_pairs()

    # --------------------------------------------------------------------------- loading
    def _load(self) -> None:
        lengths = np.array([s.num_steps for s in self.sources], dtype=np.int64)
        self.episode_starts = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]]).astype(np.int64)
        """Index of each episode's first frame in :attr:`frames`."""
        self.episode_lengths = lengths
        """Transitions per episode."""
        total_frames = int((lengths + 1).sum())
        self.frames = np.empty((total_frames, *self.image_shape), dtype=np.uint8)
        """Every frame of the split, episodes back to back."""
        # Actions aligned with frames: row g is the action taken at frame g (zero at episode ends),
        # so a window of k actions starting at frame g is a plain slice. None when action-free.
        self.frame_actions = np.zeros((total_frames, self.action_dim), dtype=np.float32) if self.has_actions else None
        self.episode_seeds = [s.seed for s in self.sources]
        for i, (source, episode) in enumerate(read_episodes(self.sources)):
            pixels, actions = episode["pixels"], episode["actions"] if self.has_actions else None
            if pixels.shape[1:] != self.image_shape:
                raise ValueError(
                    f"image shape mismatch: episode {source.index} of {source.path} has frames "
                    f"{pixels.shape[1:]}, others {self.image_shape}"
                )
            action_shape = None if actions is None else actions.shape
            if len(pixels) != source.num_steps + 1 or action_shape not in (None, (source.num_steps, self.action_dim)):
                raise ValueError(
                    f"episode {source.index} of {source.path} is inconsistent: {len(pixels)} frames and actions "
                    f"{action_shape} for {source.num_steps} steps of {self.action_dim}-d actions"
                )
            start = self.episode_starts[i]
            self.frames[start : start + len(pixels)] = pixels
            if actions is not None:
                self.frame_actions[start : start + source.num_steps] = actions
        self.frames.setflags(write=False)
        if self.has_actions:
            self.frame_actions.setflags(write=False)

    def _index_pairs(self) -> None:
        starts, offsets = [], []
        for first, length in zip(self.episode_starts, self.episode_lengths):
            for k in self.offsets:
                if k <= length:
                    t = np.arange(length - k + 1, dtype=np.int64)
                    starts.append(first + t)
                    offsets.append(np.full(len(t), k, dtype=np.int64))
        if not starts:
            raise ValueError(
                f"split {self.split!r} of {self.path} has no frame pairs: every episode is shorter than "
                f"the smallest offset {min(self.offsets)}"
            )
        self.pair_starts = np.concatenate(starts)
        """Frame index of o_t for each pair."""
        self.pair_offsets = np.concatenate(offsets)
        """Offset k of each pair."""

    # ----------------------------------------------------------------------- Dataset API
    def __len__(self) -> int:
        return len(self.pair_starts)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        if not -len(self) <= index < len(self):
            raise IndexError(f"pair index {index} out of range for {len(self)} pairs")
        start = int(self.pair_starts[index])
        k = int(self.pair_offsets[index])
        item = {
            "obs": torch.from_numpy(self.frames[start].copy()),
            "next_obs": torch.from_numpy(self.frames[start + k].copy()),
            "offset": torch.tensor(k, dtype=torch.int64),
        }
        if self.has_actions:
            window = np.zeros((self.offsets[-1], self.action_dim), dtype=np.float32)
            window[:k] = self.frame_actions[start : start + k]
            item.update(actions=torch.from_numpy(window), action=torch.from_numpy(self.frame_actions[start].copy()))
        return item

    @property
    def num_episodes(self) -> int:
        return len(self.sources)

    def transitions(self) -> Transitions:
        """Every consecutive (o_t, a_t, o_t+1) of this split's episodes, for probes and decoders."""
        episode = np.repeat(np.arange(self.num_episodes, dtype=np.int64), self.episode_lengths)
        starts = np.concatenate([first + np.arange(n) for first, n in zip(self.episode_starts, self.episode_lengths)])
        actions = self.frame_actions[starts] if self.has_actions else None
        return Transitions(self.frames[starts], actions, self.frames[starts + 1], episode)


def collate_frame_pairs(items: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Batch items like ``default_collate``, stacking with numpy.

    ``torch.stack`` of uint8 images runs an OpenMP kernel that is ~15x slower than a plain copy
    and stalls badly when the CPU is shared; pass ``collate_fn=collate_frame_pairs`` to DataLoader.
    """
    return {key: torch.from_numpy(np.stack([item[key].numpy() for item in items])) for key in items[0]}


def load_transitions(path: str | os.PathLike, split: str = "val", val_fraction: float = 0.1, seed: int = 0) -> Transitions:
    """Consecutive transitions of one split (held-out episodes by default) as arrays."""
    return FramePairDataset(path, offsets=(1,), split=split, val_fraction=val_fraction, seed=seed).transitions()


def _check_offsets(offsets: Sequence[int]) -> tuple[int, ...]:
    values = tuple(offsets) if not isinstance(offsets, (int, np.integer)) else (offsets,)
    if not values or any(not isinstance(k, (int, np.integer)) or k < 1 for k in values):
        raise ValueError(f"offsets must be a non-empty sequence of positive integers, got {offsets!r}")
    return tuple(sorted({int(k) for k in values}))


def _common_shapes(sources: list[EpisodeSource]) -> tuple[tuple[int, int, int], int]:
    """Image shape and action size shared by every source; a mismatch names both sides."""
    seen: dict = {}
    first_of_path: dict = {}
    for source in sources:
        first_of_path.setdefault(source.path, source)
    for path, source in first_of_path.items():
        info = episode_info(path, source)
        shapes = (tuple(info.image_shape), info.action_dim)
        if seen and shapes != seen["shapes"]:
            raise ValueError(
                f"mismatched episodes: {path} has image shape {shapes[0]} and action size {shapes[1]}, "
                f"but {seen['path']} has image shape {seen['shapes'][0]} and action size {seen['shapes'][1]}"
            )
        seen = seen or {"shapes": shapes, "path": path}
    return seen["shapes"]
