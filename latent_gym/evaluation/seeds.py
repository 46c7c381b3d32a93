"""Which seeds an evaluation resets with: fixed lists, the same for every policy, so results compare.

Episode ``i`` of a task is ``env.reset(seed=EVAL_SEED_START + i)`` (:data:`latent_gym.suites.EVAL_SEED_START`,
one million, far from the seeds ``latent-gym collect`` trains on). A suite's entries carry their own
seed lists (the same numbers: :func:`latent_gym.suites.get_suite` builds them from ``EVAL_SEED_START``),
and ``episodes=N`` evaluates the first ``N`` of them. A seed fixes the whole initial state (robot
noise, object poses, perturbations), so two policies evaluated on the same list start from the same
states, episode by episode.

A sharded evaluation (:class:`EvalShard`) runs part ``I`` of ``N`` of every task's list: seed index
``k`` goes to shard ``k mod N``, so the shards partition the list and their episodes pool into the
unsharded run's (:func:`~latent_gym.evaluation.merging.merge_shards`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from latent_gym.config_checks import check_int, is_int
from latent_gym.suites import EPISODES_PER_TASK, EVAL_SEED_START, Suite, SuiteEntry, get_suite

if TYPE_CHECKING:
    from latent_gym.data.sharding import Shard


def eval_seeds(episodes: int, seed_start: int = EVAL_SEED_START) -> tuple[int, ...]:
    """The reset seeds of ``episodes`` evaluation episodes: ``seed_start, seed_start + 1, ...``."""
    check_int("episodes", episodes, minimum=1)
    check_int("seed_start", seed_start, minimum=0)
    return tuple(range(seed_start, seed_start + episodes))


@dataclass(frozen=True)
class EvalTask:
    """One task setting to evaluate: what to make and which seeds to run, one episode each, in order.

    Like :class:`latent_gym.suites.SuiteEntry`, but for any registered id (not only ``latent_gym/``).
    """

    env_id: str
    """Registered Gymnasium id."""
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    """The setting's ``gym.make`` kwargs (a suite entry's perturbation levels); read-only."""
    seeds: tuple[int, ...] = ()
    """Reset seeds, one episode each: episode ``i`` uses ``seeds[i]``."""
    label: str = "default"
    """Short description of the setting (a suite entry's label)."""

    def __post_init__(self):
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"env_id must be a registered Gymnasium id, got {self.env_id!r}")
        seeds = tuple(self.seeds)
        if not seeds or not all(is_int(s, 0) for s in seeds):
            raise ValueError(f"seeds must be a non-empty sequence of integers >= 0, got {self.seeds!r}")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must not repeat (each seed is one episode), got {self.seeds!r}")
        object.__setattr__(self, "seeds", seeds)
        object.__setattr__(self, "kwargs", MappingProxyType(dict(self.kwargs)))

    @classmethod
    def from_entry(cls, entry: SuiteEntry, episodes: int | None = None) -> EvalTask:
        """The suite entry's setting with its seeds (the first ``episodes`` of them when given)."""
        if episodes is not None:
            check_int("episodes", episodes, minimum=1)
        return cls(entry.env_id, entry.kwargs, entry.seeds[:episodes], entry.label)

    @property
    def name(self) -> str:
        """``env_id`` without its namespace, plus the label unless it is the default setting."""
        base = self.env_id.rsplit("/", 1)[-1].split(":")[-1]
        return base if self.label == "default" else f"{base} [{self.label}]"


def eval_tasks(
    tasks: str | Suite | Sequence[str | SuiteEntry | EvalTask],
    episodes: int | None = None,
    seed_start: int = EVAL_SEED_START,
) -> list[EvalTask]:
    """The tasks of a suite name, a :class:`~latent_gym.suites.Suite`, or a list of env ids, entries and tasks.

    An env id gets :func:`eval_seeds` (``episodes``, default :data:`~latent_gym.suites.EPISODES_PER_TASK` = 50, from ``seed_start``); a suite entry
    keeps its own seeds, cut to the first ``episodes`` when given; an :class:`EvalTask` is kept as is.
    """
    if isinstance(tasks, str):
        tasks = get_suite(tasks)
    if isinstance(tasks, Suite):
        tasks = tasks.entries
    if not tasks:
        raise ValueError("tasks must name at least one env id, suite entry or suite")
    result = []
    for task in tasks:
        if isinstance(task, EvalTask):
            result.append(task)
        elif isinstance(task, SuiteEntry):
            result.append(EvalTask.from_entry(task, episodes))
        elif isinstance(task, str):
            result.append(EvalTask(task, {}, eval_seeds(EPISODES_PER_TASK if episodes is None else episodes, seed_start)))
        else:
            raise TypeError(f"a task is an env id, a SuiteEntry or an EvalTask, got {task!r}")
    return result


@dataclass(frozen=True)
class EvalShard:
    """The part of one task's seed list a sharded evaluation runs: seed index ``k`` goes to shard ``k mod N``."""

    shard: Shard
    """Which part, ``I/N`` (:class:`latent_gym.data.Shard`)."""
    all_seeds: tuple[int, ...]
    """The task's whole seed list, which the ``N`` shards split."""

    def __post_init__(self):
        object.__setattr__(self, "all_seeds", tuple(int(seed) for seed in self.all_seeds))
        if not self.positions:
            raise ValueError(
                f"shard {self.shard} gets no episode of a task with {len(self.all_seeds)} seed(s): "
                f"split it into at most {len(self.all_seeds)} shards"
            )

    @property
    def positions(self) -> tuple[int, ...]:
        """Indices in ``all_seeds`` of the episodes this shard runs, in order."""
        return tuple(self.shard.episode_indices(len(self.all_seeds)))

    @property
    def seeds(self) -> tuple[int, ...]:
        """The seeds this shard runs, in order."""
        return tuple(self.all_seeds[k] for k in self.positions)
