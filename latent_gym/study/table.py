"""The study's table, gathered from a study folder: per cell its axes, proxy metrics, success, cost.

:func:`cell_rows` gives one row per cell (``results.csv``); :func:`by_configuration` pools the
training seeds of a configuration (its cell minus the seed): the mean over its seed x task units
with a cluster-bootstrap interval that resamples them (seeds are the unit of replication, not
episodes), and each seed's own success.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from latent_gym.atomic_files import write_files_together
from latent_gym.study.cache import output_dir, read_record
from latent_gym.study.fingerprints import combined, stage_fingerprint
from latent_gym.study.layout import read_plan
from latent_gym.study.plan import stage_closure

PROXIES = ("linear_probe", "mlp_probe", "ssim_gain", "mse_gain", "composite")
RECORDING_KINDS = ("collect", "external")
"""Stage kinds that make or enter recordings: a cell's ``data_fingerprint`` covers every one it reads."""
SECONDS_KINDS = ("collect", "lam", "score", "annotate", "pretrain", "policy", "eval")
LAM_KEYS = ("paradigm_choice", "regularizer", "reg_weight", "latent_dim", "fdm_head", "recon_reduction")
"""What identifies a LAM design (paradigm choice, regularizer, strength, d_z, head, reduction)."""
CONFIG_KEYS = ("paradigm", *LAM_KEYS, "normalize_latents", "strategy", "random_shift")
"""What identifies a configuration (a cell without its seed)."""

NAN = float("nan")


def _number(value) -> float:
    return NAN if value is None else float(value)


def cell_rows(root: str | os.PathLike) -> list[dict[str, Any]]:
    """One row per cell of the study folder's plan, in plan order; metrics not computed yet are NaN."""
    from latent_gym.lam.config import describe_components, stand_in_notes

    root = Path(root)
    plan = read_plan(root)
    stages = plan["stages"]
    records = {key: read_record(root, stage) or {} for key, stage in stages.items()}
    fingerprints: dict[str, str | None] = {}

    def fingerprint(key: str | None) -> str | None:
        if key is not None and key not in fingerprints:
            fingerprints[key] = stage_fingerprint(records[key], output_dir(root, stages[key]))
        return fingerprints.get(key)

    def recording_fingerprint(key: str) -> str | None:
        # A [data] recording's content is fingerprinted into its stage's config when the plan is built.
        stage = stages[key]
        return stage["config"]["fingerprint"] if stage["kind"] == "external" else fingerprint(key)

    def result(key: str | None) -> dict:
        if key is None or records[key].get("state") != "done":
            return {}
        return records[key].get("result") or {}

    rows = []
    for cell in plan["cells"]:
        roles = cell["stages"]
        paradigm, regularizer = cell["paradigm"], cell["regularizer"]
        lam, score, evaluation = result(roles.get("lam")), result(roles.get("score")), result(roles.get("eval"))
        row: dict[str, Any] = {
            "cell": cell["id"],
            "grids": " ".join(cell["grids"]),
            "correlation": cell["correlation"],
            "strategy": cell["strategy"],
            "seed": cell["seed"],
            "paradigm": paradigm["label"] if paradigm else "",
            "paradigm_choice": paradigm_text(paradigm),
            "delta": (paradigm or {}).get("delta") or "",
            "flow_backend": (paradigm or {}).get("flow_backend") or "",
            "regularizer": regularizer["name"] if regularizer else "",
            "reg_weight": regularizer["weight"] if regularizer else NAN,
            "latent_dim": cell["latent_dim"] if cell["latent_dim"] is not None else 0,
            "fdm_head": cell["fdm_head"] or "",
            "recon_reduction": cell["recon_reduction"] or "",
            "normalize_latents": "" if cell["normalize_latents"] is None else bool(cell["normalize_latents"]),
            "random_shift": cell.get("random_shift", ""),  # plans written before the axis existed lack it
            "effective_reg_strength": _number(lam.get("loss_scale", {}).get("effective_reg_strength")),
            "components": describe_components(lam["components"]) if lam else ("none" if paradigm is None else "n/a"),
            "stand_ins": "; ".join(stand_in_notes(lam.get("components"))) if lam else "",
        }
        for name in PROXIES:
            row[name] = _number(score.get(name))
        overall = evaluation.get("overall", {})
        row["success"] = _number(overall.get("pc_success")) / 100
        low, high = overall.get("pc_success_ci95", (None, None))
        row["success_low"], row["success_high"] = _number(low) / 100, _number(high) / 100
        row["n_success"], row["n_episodes"] = overall.get("n_success", 0), overall.get("n_episodes", 0)
        row["avg_task_success"] = _number(overall.get("avg_task_pc_success")) / 100
        row["tasks"] = {task: values for task, values in evaluation.get("per_task", {}).items()}
        keys = stage_closure(stages, roles.values())
        # What the cell learned from, as bytes: its recordings (every collection and [data] recording it reads), LAM and annotation.
        row["data_fingerprint"] = combined(recording_fingerprint(key) for key in keys if stages[key]["kind"] in RECORDING_KINDS)
        row["lam_fingerprint"] = fingerprint(roles.get("lam"))
        row["annotation_fingerprint"] = fingerprint(roles.get("annotate"))
        for kind in SECONDS_KINDS:
            row[f"{kind}_s"] = sum(float(records[key].get("seconds") or 0.0) for key in keys if stages[key]["kind"] == kind)
        row["training_s"] = sum(row[f"{kind}_s"] for kind in ("lam", "annotate", "pretrain", "policy"))
        row["done"] = all(records[key].get("state") == "done" for key in keys)
        rows.append(row)
    return rows


def paradigm_text(paradigm: dict | None) -> str:
    if not paradigm:
        return ""
    text = paradigm["paradigm"] + (f"+{paradigm['delta']}" if paradigm.get("delta") else "")
    return text + (f"@{paradigm['flow_backend']}" if paradigm.get("flow_backend") else "")


def configuration(row: dict) -> tuple:
    return tuple(row[key] if not (isinstance(row[key], float) and math.isnan(row[key])) else None for key in CONFIG_KEYS)


GENERATION_KEYS = ("data_fingerprint", "lam_fingerprint", "annotation_fingerprint")
"""A cell's generation: the content of the data, LAM and annotation it learned from."""


class GenerationError(ValueError):
    """Rows of one configuration learned from different data, LAMs or annotations."""


def check_one_generation(rows: list[dict], what: str) -> None:
    """Raise :class:`GenerationError` naming the generations when ``rows`` (to be pooled as ``what``)
    learned from different data / LAM / annotation bytes (rows without fingerprints are not checked)."""
    generations: dict[tuple, list[str]] = {}
    for row in rows:
        key = tuple(row.get(name) for name in GENERATION_KEYS)
        if any(value is not None for value in key):
            generations.setdefault(key, []).append(str(row.get("cell", "?")))
    if len(generations) > 1:
        listed = "; ".join(
            f"{', '.join(cells)}: "
            + ", ".join(f"{name.split('_')[0]} {value or '-'}" for name, value in zip(GENERATION_KEYS, key))
            for key, cells in generations.items()
        )
        raise GenerationError(
            f"{what}: its rows come from {len(generations)} generations of data/LAM/annotation ({listed}); "
            "rerun them from one generation, or report the generations apart"
        )


def task_counts(row: dict) -> dict[str, tuple[int, int]]:
    """Task -> (successes, episodes) of one cell's evaluation; its overall counts under ``"all"``
    when it has no per-task result (tasks without episodes are left out)."""
    per_task = {task: (int(v["n_success"]), int(v["n_episodes"])) for task, v in row["tasks"].items() if v["n_episodes"]}
    if per_task:
        return per_task
    return {"all": (int(row["n_success"]), int(row["n_episodes"]))} if row["n_episodes"] else {}


def _mean_rate(counts: list[tuple[int, int]]) -> float:
    """The mean of the rates of ``(successes, episodes)`` pairs with episodes; NaN without any."""
    rates = [s / n for s, n in counts if n]
    return sum(rates) / len(rates) if rates else NAN


def _mean_task_rate(row: dict) -> float:
    """One cell's success as the mean of its tasks' rates (its ``success`` without per-task counts)."""
    counts = list(task_counts(row).values())
    return _mean_rate(counts) if counts else row["success"]


def by_configuration(rows: list[dict]) -> list[dict]:
    """One row per configuration with a result, its seeds pooled.

    ``success`` is the mean over the seed x task units (``statistics.pooled_success``) and
    ``success_low`` / ``success_high`` its 95% cluster-bootstrap interval (seeds and tasks, then
    episodes within them); a configuration of one seed has the Wilson interval of that seed's
    episodes instead (``success_interval``: ``"seeds"`` or ``"wilson"``). ``seed_success`` maps each
    seed to its mean over the tasks, ``tasks`` each task to its counts and its mean over seeds
    (``rate``), ``seeds`` lists the seeds; counts are summed over every episode."""
    from latent_gym.evaluation.results import wilson_interval
    from latent_gym.evaluation.statistics import pooled_success

    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if not math.isnan(row["success"]):
            groups.setdefault(configuration(row), []).append(row)
    pooled = []
    for members in groups.values():
        check_one_generation(members, f"configuration {members[0]['cell']}")
        first = dict(members[0])
        units = {(m["seed"], task): counts for m in members for task, counts in task_counts(m).items()}
        successes, episodes = sum(m["n_success"] for m in members), sum(m["n_episodes"] for m in members)
        seed_success = {m["seed"]: _mean_task_rate(m) for m in members}
        if len(members) > 1 and units:
            result = pooled_success(units)
            success, low, high, interval = result.rate, result.low, result.high, "seeds"
        else:  # one seed: its episodes are all there is, and the spread between seeds is unknown
            success = sum(seed_success.values()) / len(seed_success)
            (low, high), interval = wilson_interval(successes, episodes), "wilson"
        first.update(
            success=success,
            success_low=low,
            success_high=high,
            success_interval=interval,
            seed_success=seed_success,
            n_success=successes,
            n_episodes=episodes,
            seeds=sorted(m["seed"] for m in members),
            cells=len(members),
            training_s=sum(m["training_s"] for m in members) / len(members),
        )
        tasks: dict[str, list] = {}
        for member in members:
            for task, values in member["tasks"].items():
                tasks.setdefault(task, []).append(values)
        first["tasks"] = {
            task: {
                "n_success": sum(v["n_success"] for v in values),
                "n_episodes": sum(v["n_episodes"] for v in values),
                "rate": _mean_rate([(v["n_success"], v["n_episodes"]) for v in values]),
            }
            for task, values in tasks.items()
        }
        pooled.append(first)
    return pooled


CSV_COLUMNS = (
    "cell",
    "grids",
    "correlation",
    "strategy",
    "seed",
    "paradigm",
    "paradigm_choice",
    "delta",
    "flow_backend",
    "regularizer",
    "reg_weight",
    "effective_reg_strength",
    "latent_dim",
    "fdm_head",
    "recon_reduction",
    "normalize_latents",
    "random_shift",
    "components",
    *GENERATION_KEYS,
    *PROXIES,
    "success",
    "success_low",
    "success_high",
    "n_success",
    "n_episodes",
    "avg_task_success",
    *(f"{kind}_s" for kind in SECONDS_KINDS),
    "training_s",
    "done",
)


def write_csv(rows: list[dict], path: Path) -> None:
    """``results.csv``: :data:`CSV_COLUMNS`, then one success column per task (``success[<task>]``)."""
    import csv

    tasks = sorted({task for row in rows for task in row["tasks"]})

    def write(temporary: Path) -> None:
        with open(temporary, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow([*CSV_COLUMNS, *(f"success[{task}]" for task in tasks)])
            for row in rows:
                values = []
                for column in CSV_COLUMNS:
                    value = row[column]
                    values.append("" if isinstance(value, float) and math.isnan(value) else value)
                for task in tasks:
                    entry = row["tasks"].get(task)
                    values.append("" if entry is None else entry["n_success"] / max(entry["n_episodes"], 1))
                writer.writerow(values)

    write_files_together({path: write})
