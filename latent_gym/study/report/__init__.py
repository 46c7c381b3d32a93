"""``DIR/report.md``, ``DIR/results.csv`` and ``DIR/figures/*.png``: the study's tables in the
paper's forms, each beside the paper's numbers, and its findings with a three-valued verdict.

The unit of replication is the training seed (with the task, and the LAM context where a finding
averages over several): episodes of one seed share its weights, so every pooled success is the
mean over seed x task units with a cluster-bootstrap interval (``statistics.pooled_success``);
Wilson intervals appear only for one seed's episodes. A finding is a paired comparison of matched
cells, in which only the axis under study differs (``statistics.paired_comparison``): the mean
paired difference, its 95% interval, the sign-flip p, the number of units and a verdict of
"agrees", "disagrees" or "cannot say", beside the paper's own difference and the units it would
take to see it. The report opens with a table of every finding.

Tables are like for like: an analysis that varies one axis (the paradigm, the strength, d_z, the
normalization, the strategy) averages only over the settings of the other axes that appear with
every value of it (its "matched contexts"), so a paradigm is never compared on other
regularizers than its rivals.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

from latent_gym.atomic_files import write_text
from latent_gym.study.layout import read_plan, read_spec, spec_summary
from latent_gym.study.report.common import CSV_FILE, FIGURES_DIR, REPORT_FILE, _Figures, _finite, _lam_rows, _stand_ins, matched
from latent_gym.study.report.correlation import _proxies
from latent_gym.study.report.findings import Finding, _findings_table
from latent_gym.study.report.latents import _fdm_heads, _latent_dims, _normalization
from latent_gym.study.report.proxy_only import proxy_only_sections
from latent_gym.study.report.sections import _cells_table, _paradigms, _strengths
from latent_gym.study.report.strategies import _strategies
from latent_gym.study.spec import DATA_KINDS, STAGE_KINDS
from latent_gym.study.table import by_configuration, cell_rows, write_csv

__all__ = ["CSV_FILE", "FIGURES_DIR", "REPORT_FILE", "Finding", "matched", "write_report"]


def _cost(plan: dict, root: Path) -> list[str]:
    from latent_gym.study.cache import read_record

    per_kind: dict[str, list[float]] = {}
    for stage in plan["stages"].values():
        record = read_record(root, stage) or {}
        if record.get("state") == "done":
            per_kind.setdefault(stage["kind"], []).append(float(record.get("seconds") or 0.0))
    total = sum(sum(v) for v in per_kind.values())
    lines = [
        "## Cost",
        "",
        f"Wall-clock seconds of the finished stages on {platform.machine()} with {os.cpu_count()} CPU cores (as recorded; shared "
        "stages once). A cell's training cost in the table above counts its LAM, annotation, pretraining and policy stages in full, "
        "shared or not.",
        "",
        "| stage | count | total s | mean s |",
        "|---|---|---|---|",
    ]
    for kind, seconds in sorted(per_kind.items(), key=lambda item: STAGE_KINDS.index(item[0])):
        lines.append(f"| {kind} | {len(seconds)} | {sum(seconds):.0f} | {sum(seconds) / len(seconds):.1f} |")
    lines += [f"| all | {sum(len(v) for v in per_kind.values())} | {total:.0f} | |", ""]
    return lines


COLLECTED_NAMES = {"videos": "action-free videos", "demos": "demos", "probe": "probe episodes"}


def _data_text(plan: dict, root: Path, summary: dict) -> str:
    """What the study's cells read: the kinds collected per task, then each ``[data]`` recording."""
    from latent_gym.study.cache import read_record

    external = {stage["config"]["kind"]: stage for stage in plan["stages"].values() if stage["kind"] == "external"}
    collect = summary["collect"]
    collected = [f"{collect[kind]} {COLLECTED_NAMES[kind]}" for kind in DATA_KINDS if kind not in external and summary["tasks"]]
    parts = []
    if collected:
        listed = ", ".join(collected[:-1]) + (" and " if len(collected) > 1 else "") + collected[-1]
        parts.append(f"{listed} per task at {collect['image_size']} px")
    for kind in DATA_KINDS:
        if kind in external:
            config = external[kind]["config"]
            result = (read_record(root, external[kind]) or {}).get("result") or {}
            count = f"{result['episodes']} episodes, " if "episodes" in result else ""
            lossy = ", frames through a lossy codec" if result.get("lossy_frames") else ""
            parts.append(f"{kind} from `{config['path']}` ({count}fingerprint {config['fingerprint']}{lossy})")
        elif kind in summary.get("data", {}):  # named, but nothing reads it (a proxy-only study's demos)
            parts.append(f"{kind} `{summary['data'][kind]}` given but unused: no policy is trained")
    return "; ".join(parts)


def write_report(root: str | os.PathLike) -> Path:
    """Write ``report.md``, ``results.csv`` and ``figures/`` for the study folder ``root``; returns the report's path."""
    root = Path(root)
    plan = read_plan(root)
    summary = plan.get("summary") or spec_summary(read_spec(root))  # folders from before plan.json had it
    rows = cell_rows(root)
    write_csv(rows, root / CSV_FILE)
    figures = _Figures(root / FIGURES_DIR)
    if not summary["tasks"]:
        return _write_proxy_only_report(root, plan, summary, rows, figures)
    pooled = by_configuration(rows)
    finished = [row for row in rows if _finite(row["success"])]
    findings: list[Finding] = []
    sections = [
        *_paradigms(finished, figures, findings),
        *_strengths(finished, figures, findings),
        *_strategies(finished, findings),
        *_proxies(pooled, figures, findings),
        *_latent_dims(finished, figures, findings),
        *_normalization(finished, figures, findings),
        *_fdm_heads(finished, findings),
    ]
    done = sum(row["done"] for row in rows)
    tasks = f"suite {summary['suite']}" if summary["suite"] else ", ".join(summary["tasks"])
    lines = [
        f"# Study {plan['name']!r}",
        "",
        summary["description"],
        "",
        f"{done} of {len(rows)} cells done ({len(pooled)} configurations with a closed-loop result). Tasks: {tasks}; "
        f"{_data_text(plan, root, summary)}; evaluation: {summary['eval_episodes']} episodes per task. Spec: "
        f"`{plan['source'] or 'inline'}` (copied to `spec.toml`); every number below is in `{CSV_FILE}` (one row per cell).",
        "",
        "**Stand-ins.** The policy backbone is a small "
        f"{summary['policy_backbone']} (width {summary['policy_width']}) trained from scratch, standing in for the paper's "
        f"Qwen3-VL-4B; the LAMs are {summary['lam_backbone']} models, not the paper's 700M transformer. {_stand_ins(_lam_rows(rows))} "
        "A random-conv encoder stands in for DINOv2 wherever no DINOv2 weights were given, and OpenCV flow (DIS flow, Farneback "
        "flow) for RAFT wherever no RAFT weights were given: such rows are named after what they ran, and the paper's claims "
        'about the real methods get "cannot say (stand-in: ...)". SEA-RAFT runs only through `flow_backend = "sea_raft"` '
        "(ptlflow and a local checkpoint); a study without it has no SEA-RAFT row.",
        "",
        *_findings_table(findings),
        "## Cells",
        "",
        "Per configuration (a cell without its seed): success is the mean over its seed x task units with the 95% "
        "cluster-bootstrap interval (resampling seeds and tasks, then episodes within them); a configuration of one seed has "
        "the Wilson interval of its episodes instead. per seed: each seed's mean over the tasks; per task: the mean over seeds.",
        "",
        *_cells_table(pooled),
        "",
        "λ (eff.): the strength as set, then its effective strength against a summed reconstruction error.",
        "",
        *sections,
        *_cost(plan, root),
    ]
    path = root / REPORT_FILE
    write_text(path, "\n".join(lines) + "\n")
    return path


def _write_proxy_only_report(root: Path, plan: dict, summary: dict, rows: list[dict], figures: _Figures) -> Path:
    """The report of a study without tasks: its LAM designs and their proxies, no success."""
    done = sum(row["done"] for row in rows)
    lines = [
        f"# Study {plan['name']!r}",
        "",
        summary["description"],
        "",
        f"A proxy-only study (no [tasks]): Stage I and the proxy metrics of {len(rows)} LAM design(s), {done} done. Data: "
        f"{_data_text(plan, root, summary)}; the LAMs read frames at {summary.get('lam_image_size', '?')} px. Spec: "
        f"`{plan['source'] or 'inline'}` (copied to `spec.toml`); every number below is in `{CSV_FILE}` (one row per design).",
        "",
        f"**Stand-ins.** The LAMs are {summary['lam_backbone']} models, not the paper's 700M transformer. {_stand_ins(rows)}",
        "",
        *proxy_only_sections(rows, figures),
        *_cost(plan, root),
    ]
    path = root / REPORT_FILE
    write_text(path, "\n".join(lines) + "\n")
    return path
