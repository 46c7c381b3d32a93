"""Whether a recording carries action labels, and the checks that keep the two kinds apart.

The paper's pipeline reads two kinds of data: action-free videos (Stage I trains the LAM on
them, Stage II labels them with its IDM) and a few action-labelled demonstrations (Stage III).
``latent-gym collect --strip-actions`` records the first kind; an episode's ``latent_gym.json``
then says ``"has_actions": false`` (episodes without the key, older ones and plain Minari
datasets, have actions). Commands that read one kind call :func:`require_action_free` or
:func:`require_labelled` on their input, so the wrong kind fails with one clear line instead of
NaN actions somewhere downstream.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence

from latent_gym.data.minari_io import EpisodeSource, episode_sources, read_episode_record, record_has_actions


def one_kind(records: Iterable[tuple[os.PathLike, dict | None]], where: str | os.PathLike) -> bool:
    """Whether the episodes of ``records`` ((episode folder, its latent_gym.json or None) pairs,
    from ``where``) carry actions; ValueError naming ``where`` when some do and some do not."""
    labelled, action_free = None, None
    for episode_dir, record in records:
        if record_has_actions(record):
            labelled = labelled or episode_dir
        else:
            action_free = action_free or episode_dir
        if labelled is not None and action_free is not None:
            raise ValueError(
                f"{os.fspath(where)} mixes action-labelled and action-free episodes ({labelled} has actions, "
                f"{action_free} was recorded with --strip-actions); keep the two kinds in separate recordings"
            )
    return action_free is None


def sources_have_actions(sources: Sequence[EpisodeSource], where: str | os.PathLike) -> bool:
    """:func:`one_kind` of episode sources (their latent_gym.json read where not yet read)."""
    return one_kind(
        ((source.path, source.record if source.record is not None else read_episode_record(source.path)) for source in sources),
        where,
    )


def has_actions(path: str | os.PathLike) -> bool:
    """Whether every episode of the recording at ``path`` carries actions (False: action-free).

    Raises ValueError if the recording mixes both kinds, FileNotFoundError if there is none.
    """
    return sources_have_actions(episode_sources(path), path)


def require_action_free(path: str | os.PathLike, what: str = "--videos") -> None:
    """Raise ValueError (naming the flag ``what``) unless the recording at ``path`` is action-free."""
    if has_actions(path):
        raise ValueError(
            f"{what} {os.fspath(path)} holds action-labelled episodes; the action-free set must not carry actions: "
            "collect it with --strip-actions"
        )


def require_labelled(path: str | os.PathLike, what: str = "--demos", *, reason: str = "the labelled set needs actions") -> None:
    """Raise ValueError (naming the flag ``what`` and why actions are needed, ``reason``) if the
    recording at ``path`` is action-free."""
    if not has_actions(path):
        raise ValueError(f"{what} {os.fspath(path)} is action-free (collected with --strip-actions): {reason}")
