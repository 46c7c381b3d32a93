"""Whole recorded episodes as arrays, for analysis and for consumers that need full videos."""

from __future__ import annotations

import os

from latent_gym.data.minari_io import episode_info, episode_sources, read_episodes


def load_episodes(path: str | os.PathLike) -> list[dict]:
    """Every episode behind ``path`` in canonical order (by seed).

    Each is a dict: ``pixels`` uint8 (T+1, H, W, 3), ``actions`` float32 (T, d_a), ``rewards``
    float64 (T,), ``is_success`` bool (T,) (after each step), ``terminations`` and ``truncations``
    bool (T,), ``state`` (T+1, d_s) where recorded, ``seed`` (int or None), ``task_id``,
    ``camera``, ``env_id`` and ``instruction`` strings.
    """
    episodes = []
    infos: dict = {}
    for source, arrays in read_episodes(episode_sources(path)):
        if source.path not in infos:
            infos[source.path] = episode_info(source.path, source)
        info = infos[source.path]
        arrays.update(
            seed=source.seed, task_id=info.task_id, camera=info.camera, env_id=info.env_id, instruction=info.instruction
        )
        episodes.append(arrays)
    return episodes
