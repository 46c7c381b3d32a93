"""``latent-gym study status DIR``: the state of every cell from the stage records on disk, the
stages left and the time they should take (:class:`TimeLeft`, also the ETA of ``study run``'s log)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from latent_gym.study.cache import effective_state, log_path, read_record
from latent_gym.study.layout import read_plan
from latent_gym.study.plan import stage_closure

CELL_STATES = ("done", "running", "failed", "interrupted", "pending")


def _kind(stage) -> str:
    return stage.kind if hasattr(stage, "kind") else stage["kind"]


def _done_seconds(record: dict | None) -> float | None:
    """How long a finished stage took (None unless its record says done, with seconds)."""
    if not record or record.get("state") != "done" or not isinstance(record.get("seconds"), (int, float)):
        return None
    return float(record["seconds"])


@dataclass
class TimeLeft:
    """An estimate of the time a study's unfinished stages take: per stage kind, the mean duration
    of its finished stages times its unfinished ones (divided by the stages that run at once)."""

    done: int
    """Stages finished."""
    total: int
    """Stages in all."""
    seconds_by_kind: dict[str, list[float]]
    """Durations of the finished stages, by kind."""
    left_by_kind: dict[str, int]
    """Unfinished stages, by kind (in plan order)."""
    parallel: int = 1
    """Stages run at once (a local pool's workers); the sum of the stage times is divided by it."""

    @classmethod
    def of(cls, root: str | os.PathLike | None, stages, parallel: int = 1) -> TimeLeft:
        """From the stage records in ``root`` (None: nothing done) of ``stages`` (:class:`Stage` or plan.json dicts)."""
        seconds: dict[str, list[float]] = {}
        left: dict[str, int] = {}
        for stage in stages:
            took = _done_seconds(read_record(root, stage)) if root is not None else None
            if took is None:
                left[_kind(stage)] = left.get(_kind(stage), 0) + 1
            else:
                seconds.setdefault(_kind(stage), []).append(took)
        return cls(sum(map(len, seconds.values())), len(stages), seconds, left, parallel)

    def finished(self, kind: str, record: dict) -> None:
        """Count a stage of ``kind`` that just ended (its record; a failed one is not run again, nor timed)."""
        if self.left_by_kind.get(kind, 0) > 0:
            self.left_by_kind[kind] -= 1
        self.done += 1
        took = _done_seconds(record)
        if took is not None:
            self.seconds_by_kind.setdefault(kind, []).append(took)

    def mean(self, kind: str) -> float | None:
        seconds = self.seconds_by_kind.get(kind)
        return sum(seconds) / len(seconds) if seconds else None

    @property
    def left(self) -> int:
        return sum(self.left_by_kind.values())

    @property
    def untimed(self) -> list[str]:
        """Kinds with unfinished stages and none finished to time them by."""
        return [kind for kind, n in self.left_by_kind.items() if n and self.mean(kind) is None]

    @property
    def seconds(self) -> float:
        """Estimated seconds left for the timed kinds."""
        stage_seconds = sum((self.mean(kind) or 0.0) * n for kind, n in self.left_by_kind.items())
        return stage_seconds / max(1, self.parallel)

    def eta(self) -> str:
        """``~3 min left``, ``~3 min left + untimed eval``, ``no estimate yet (untimed: lam, eval)`` or ``nothing left``."""
        if not self.left:
            return "nothing left"
        kinds = self.untimed
        untimed = ", ".join(kinds[:3]) + (f" +{len(kinds) - 3} more" if len(kinds) > 3 else "")
        if len(kinds) == sum(n > 0 for n in self.left_by_kind.values()):
            return f"no estimate yet (untimed: {untimed})"
        return f"~{format_duration(self.seconds)} left" + (f" + untimed {untimed}" if kinds else "")


def format_duration(seconds: float) -> str:
    """``45 s``, ``12 min``, ``3.5 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


@dataclass(frozen=True)
class CellStatus:
    id: str
    state: str
    """``done`` (every stage), ``failed`` (a stage failed: ``failed_stage`` and ``log``),
    ``running`` (a live process runs one of its stages), ``interrupted`` (a run stopped inside
    one; rerun to resume) or ``pending``."""
    stages_done: int
    stages: int
    failed_stage: str | None = None
    error: str | None = None
    log: Path | None = None


def cell_states(root: str | os.PathLike) -> list[CellStatus]:
    """One :class:`CellStatus` per cell of the study folder's plan, in plan order."""
    root = Path(root)
    plan = read_plan(root)
    stages = plan["stages"]
    state_of = {key: effective_state(root, stage) for key, stage in stages.items()}

    result = []
    for cell in plan["cells"]:
        keys = stage_closure(stages, cell["stages"].values())
        states = [state_of[key] for key in keys]
        failed = next((key for key in keys if state_of[key] == "failed"), None)
        if failed is not None:
            record = read_record(root, stages[failed]) or {}
            result.append(
                CellStatus(
                    cell["id"],
                    "failed",
                    states.count("done"),
                    len(keys),
                    stages[failed]["name"],
                    record.get("error"),
                    log_path(root, stages[failed]),
                )
            )
            continue
        state = next((s for s in ("running", "interrupted") if s in states), None)
        if state is None:
            state = "done" if all(s == "done" for s in states) else "pending"
        result.append(CellStatus(cell["id"], state, states.count("done"), len(keys)))
    return result


def progress_bar(done: int, total: int, width: int = 20) -> str:
    """``[#######-------------]``: the done share of ``total``."""
    filled = round(width * done / total) if total else width
    return "[" + "#" * filled + "-" * (width - filled) + "]"


def stages_line(root: str | os.PathLike) -> str:
    """The stages done and left in a study folder and the estimated time left (from each kind's finished stages)."""
    time_left = TimeLeft.of(root, list(read_plan(root)["stages"].values()))
    line = f"stages {progress_bar(time_left.done, time_left.total)} {time_left.done}/{time_left.total} done"
    if not time_left.left:
        return line
    left = ", ".join(f"{n} {kind}" for kind, n in time_left.left_by_kind.items() if n)
    return f"{line}, {time_left.left} left ({left}); {time_left.eta()} at the mean duration of each kind's finished stages"


def format_status(root: str | os.PathLike, cells: list[CellStatus] | None = None) -> str:
    """What ``latent-gym study status`` prints: the cells per state, the stages left with the
    estimated time left, and the cell table."""
    cells = cell_states(root) if cells is None else cells
    counts = {state: sum(cell.state == state for cell in cells) for state in CELL_STATES}
    lines = [
        f"{root}: {len(cells)} cells: " + ", ".join(f"{counts[state]} {state}" for state in CELL_STATES if counts[state]),
        stages_line(root),
        "",
        "| cell | state | stages done | failed stage | log |",
        "|---|---|---|---|---|",
    ]
    for cell in cells:
        failed = f"{cell.failed_stage}: {cell.error}" if cell.failed_stage else ""
        lines.append(f"| {cell.id} | {cell.state} | {cell.stages_done}/{cell.stages} | {failed} | {cell.log or ''} |")
    return "\n".join(lines)
