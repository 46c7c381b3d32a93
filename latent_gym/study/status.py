"""``latent-gym study status DIR``: the state of every cell from the stage records on disk."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from latent_gym.study.cache import effective_state, log_path, read_record
from latent_gym.study.plan import stage_closure
from latent_gym.study.runner import read_plan

CELL_STATES = ("done", "running", "failed", "interrupted", "pending")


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


def format_status(root: str | os.PathLike, cells: list[CellStatus] | None = None) -> str:
    """The status table ``latent-gym study status`` prints."""
    cells = cell_states(root) if cells is None else cells
    counts = {state: sum(cell.state == state for cell in cells) for state in CELL_STATES}
    lines = [
        f"{root}: {len(cells)} cells: " + ", ".join(f"{counts[state]} {state}" for state in CELL_STATES if counts[state]),
        "",
        "| cell | state | stages done | failed stage | log |",
        "|---|---|---|---|---|",
    ]
    for cell in cells:
        failed = f"{cell.failed_stage}: {cell.error}" if cell.failed_stage else ""
        lines.append(f"| {cell.id} | {cell.state} | {cell.stages_done}/{cell.stages} | {failed} | {cell.log or ''} |")
    return "\n".join(lines)
