"""``run_study``: plan a spec, run the stages of its cells (or of one shard of them), write the report.

DIR/spec.toml, DIR/plan.json      the spec and its plan (:mod:`latent_gym.study.layout`)
DIR/stages/...                    the cache (:mod:`latent_gym.study.cache`)
DIR/report.md, DIR/results.csv, DIR/figures/*.png
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from latent_gym.stops import Stopped
from latent_gym.study.backends import make_backend, run_stages
from latent_gym.study.layout import write_plan
from latent_gym.study.plan import build_plan, parse_shard
from latent_gym.study.spec import StudySpec, load_spec
from latent_gym.study.status import TimeLeft


@dataclass(frozen=True)
class StudyRun:
    """What one ``run_study`` call did."""

    out: Path
    cells: int
    """Cells of this run (its shard)."""
    stages: dict[str, str]
    """Stage key -> done, failed or blocked."""
    seconds: float

    @property
    def failed(self) -> int:
        return sum(state != "done" for state in self.stages.values())

    @property
    def ok(self) -> bool:
        return self.failed == 0


def plan_summary(spec: StudySpec | str | os.PathLike, out: str | os.PathLike | None = None, shard: str | None = None) -> str:
    """What a run would do, without running it: cells per grid, stages per kind (and how many are
    done in ``out``), optimizer steps and episodes, and where ``out`` has finished stages of a
    kind, the remaining time at their mean duration."""
    spec = spec if isinstance(spec, StudySpec) else load_spec(spec)
    plan = build_plan(spec)
    index, count = parse_shard(shard)
    cells = plan.shard(index, count)
    stages = plan.needed(cells)
    grids = {grid.name: sum(grid.name in cell.grids for cell in cells) for grid in spec.grids}
    lines = [
        f"study {spec.name!r}: {len(cells)} cells" + (f" (shard {index}/{count} of {len(plan.cells)})" if count > 1 else ""),
        "cells per grid: " + ", ".join(f"{name} {n}" for name, n in grids.items()),
        "",
        "| stage | count | done | work | mean s (done) | remaining s (est.) |",
        "|---|---|---|---|---|---|",
    ]
    time_left = TimeLeft.of(out, stages)
    for kind in dict.fromkeys(stage.kind for stage in stages):
        group = [stage for stage in stages if stage.kind == kind]
        mean, todo = time_left.mean(kind), time_left.left_by_kind.get(kind, 0)
        lines.append(
            f"| {kind} | {len(group)} | {len(time_left.seconds_by_kind.get(kind, []))} | {_work(group)} | "
            f"{'' if mean is None else f'{mean:.1f}'} | {'' if mean is None else f'{mean * todo:.0f}'} |"
        )
    unknown = time_left.untimed
    missing = f" plus the {', '.join(unknown)} stages (none done yet to time them by)" if unknown else ""
    lines += ["", f"estimated remaining: {time_left.seconds:.0f} s{missing}"]
    return "\n".join(lines)


def _work(stages: list) -> str:
    """Optimizer steps or episodes of a group of stages of one kind."""
    kind = stages[0].kind
    if kind == "collect":
        return f"{sum(stage.config['episodes'] for stage in stages)} episodes"
    if kind == "lam":
        return (
            f"{sum(stage.config['train']['steps'] for stage in stages)} steps (batch {stages[0].config['train']['batch_size']})"
        )
    if kind in ("pretrain", "policy"):
        return (
            f"{sum(stage.config['stage']['steps'] for stage in stages)} steps (batch {stages[0].config['stage']['batch_size']})"
        )
    if kind == "eval":
        from latent_gym.suites import get_suite

        tasks = stages[0].config["tasks"]
        entries = len(tasks) if isinstance(tasks, list) else len(get_suite(tasks).entries)
        return f"{stages[0].config['episodes'] * entries * len(stages)} episodes"
    return ""


def run_study(
    spec: StudySpec | str | os.PathLike,
    out: str | os.PathLike,
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    shard: str | None = None,
    threads: int = 0,
    report: bool = True,
    log: Callable[[str], None] | None = None,
    tracking: str = "none",
) -> StudyRun:
    """Run the cells of ``spec`` (a :class:`StudySpec`, a TOML path or a preset name) into ``out``.

    Finished stages are reused (their keys match), interrupted ones resume, failed ones are
    retried; a failed stage blocks only the stages that need it. ``shard="I/N"`` runs the I-th of
    N deterministic parts of the cells (:meth:`Plan.shard`). ``threads``: torch threads of each
    local stage (0: its kind's ``[resources] num_cpus``, 1 unless the spec says otherwise; on a
    CPU shared with other jobs 1 is often fastest, as threads wait on each other). The report is rewritten at the end
    from every finished stage in ``out`` (``report=False`` skips it). ``tracking`` (``tensorboard``,
    ``wandb``) logs every training stage's metrics there too, one run per stage named after it and
    grouped by the study folder; ``none`` keeps each kind's ``[resources] log``.
    """
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    spec = spec if isinstance(spec, StudySpec) else load_spec(spec)
    index, count = parse_shard(shard)
    plan = build_plan(spec)
    root = Path(out).resolve()
    backend_object = make_backend(backend, workers, address, threads)
    write_plan(root, spec, plan)
    cells = plan.shard(index, count)
    stages = plan.needed(cells)
    part = f" (shard {index}/{count})" if count > 1 else ""
    # The ETA divides by the stages a local pool runs at once (a Ray cluster's size is not known here).
    time_left = TimeLeft.of(root, stages, parallel=workers if backend == "local" else 1)
    eta = f", {time_left.eta()}" if time_left.done and time_left.left else ""
    log(f"study {spec.name!r}{part}: {len(cells)} of {len(plan.cells)} cells, {len(stages)} stages{eta}, in {root}")

    def progress(stage, record: dict) -> str:
        time_left.finished(stage.kind, record)
        return time_left.eta()

    start = time.perf_counter()
    try:
        resources = spec.resources
        if tracking != "none":
            resources = {kind: dataclasses.replace(value, log=tracking) for kind, value in resources.items()}
        states = run_stages(root, stages, backend_object, resources, log, progress)
    except Stopped:
        backend_object.stop()  # the stages still running stop too (and checkpoint) before the pool closes
        raise
    finally:
        backend_object.close()
    result = StudyRun(root, len(cells), states, time.perf_counter() - start)
    if report:
        from latent_gym.study.report import write_report

        path = write_report(root)
        log(f"report: {path}")
    return result
