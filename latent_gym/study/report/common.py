"""The report's helpers: its file names, number and percent formatting, the strategy registry,
matched rows, stand-in notes and the random-shift text, a configuration's name, and the figures
folder (``_Figures``) with its heatmap."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from latent_gym.study.table import CONFIG_KEYS, LAM_KEYS

REPORT_FILE = "report.md"
CSV_FILE = "results.csv"
FIGURES_DIR = "figures"
PAPER_SHIFT = 0
"""The paper trains its policies without random-shift augmentation."""


# ----------------------------------------------------------------------------------- helpers
def _statistics():
    from latent_gym.evaluation import statistics  # lazily: it loads torch through latent_gym.evaluation

    return statistics


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _pct(value) -> str:
    return f"{100 * value:.1f}%" if _finite(value) else "n/a"


def _num(value, digits: int = 4) -> str:
    return f"{value:.{digits}f}" if _finite(value) else "n/a"


def _mean(values) -> float:
    values = [v for v in values if _finite(v)]
    return sum(values) / len(values) if values else float("nan")


def _registry():
    from latent_gym.policies.strategies import STRATEGIES  # lazily: importing latent_gym.study loads no torch

    return STRATEGIES


def _strategy(name: str):
    return _registry()[name]


def _ordered(names) -> list[str]:
    """``names`` in the strategy registry's order."""
    names = set(names)
    return [name for name in _registry().names() if name in names]


def _proxy_strategies() -> list[str]:
    """The strategies whose policies the proxy correlation and the normalization gap read (the paper: DAP, LAP)."""
    return [s.name for s in _registry() if s.proxy_study]


def _lam_rows(rows: list[dict]) -> list[dict]:
    return [row for row in rows if _strategy(row["strategy"]).uses_latents]


def _baseline_rows(rows: list[dict]) -> list[dict]:
    return [row for row in rows if not _strategy(row["strategy"]).uses_latents]


def matched(rows: list[dict], vary: Sequence[str]) -> tuple[list[dict], int, bool]:
    """The rows of contexts (every other configuration key) that hold every value of ``vary``;
    (rows, contexts kept, balanced). With no complete context every row is kept (unbalanced)."""
    others = _context(*vary)
    values = {tuple(row[key] for key in vary) for row in rows}
    contexts: dict[tuple, list[dict]] = {}
    for row in rows:
        contexts.setdefault(tuple(_hashable(row[key]) for key in others), []).append(row)
    kept = [group for group in contexts.values() if {tuple(row[key] for key in vary) for row in group} == values]
    if not kept:
        return rows, len(contexts), False
    return [row for group in kept for row in group], len(kept), True


def _context(*vary: str) -> list[str]:
    """The configuration keys that must be equal for two cells to be matched on ``vary`` (the
    paradigm's label follows its choice)."""
    return [key for key in CONFIG_KEYS if key not in vary and key != "paradigm"]


def _hashable(value):
    return None if isinstance(value, float) and math.isnan(value) else value


def _lam_mean(rows: list[dict], column: str) -> float:
    """The mean of a LAM-level column (a proxy) over the distinct LAMs of ``rows``, each counted once."""
    per_lam = {tuple(_hashable(row[key]) for key in LAM_KEYS): row[column] for row in rows}
    return _mean(per_lam.values())


def _stand_ins(rows: list[dict]) -> str:
    components = sorted({row["components"] for row in rows if row["components"] not in ("none", "n/a", "")})
    used = "; ".join(components) if components else "none (these LAMs run no frozen feature encoder or flow estimator)"
    return f"Frozen components: {used}."


def _stand_in_note(rows: list[dict]) -> str:
    """The stand-ins the LAMs of ``rows`` ran ("random-conv for DINOv2; DIS flow for RAFT"), "" for none."""
    notes = sorted({note for row in rows for note in (row.get("stand_ins") or "").split("; ") if note})
    return "; ".join(notes)


def _shift_text(shift) -> str:
    if shift == "":
        return "the policies' random shift is not recorded (a plan from before the axis)"
    paper_setting = "the paper's setting: no augmentation" if shift == PAPER_SHIFT else "NOT the paper's setting: it uses none"
    return f"random shift {shift} px ({paper_setting})"


def _paper_shift_rows(rows: list[dict]) -> tuple[list[dict], object]:
    """The rows of one random-shift setting, the paper's (0 px) where the study has it; and that setting."""
    shifts = sorted({row["random_shift"] for row in rows if row["random_shift"] != ""})
    if not shifts:
        return rows, ""
    shift = PAPER_SHIFT if PAPER_SHIFT in shifts else shifts[0]
    return [row for row in rows if row["random_shift"] == shift], shift


def _config_name(row: dict) -> str:
    norm = ", normalized" if row["normalize_latents"] is True else ""
    reduction = f", {row['recon_reduction']}-reduced" if row["recon_reduction"] not in ("mean", "") else ""
    return f"{row['paradigm']} ({row['paradigm_choice']}), {row['regularizer']}({row['reg_weight']:g}), d_z={row['latent_dim']}{reduction}{norm}"


# ----------------------------------------------------------------------------------- figures
class _Figures:
    def __init__(self, folder: Path) -> None:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt

        self.plt, self.folder, self.written = plt, folder, []
        folder.mkdir(parents=True, exist_ok=True)

    def save(self, figure, name: str) -> str:
        path = self.folder / name
        figure.tight_layout()
        figure.savefig(path, dpi=110)
        self.plt.close(figure)
        self.written.append(path)
        return f"![{name}]({FIGURES_DIR}/{name})"


def _heatmap(axis, values, rows, columns, title) -> None:
    image = axis.imshow(values, cmap="viridis", aspect="auto")
    axis.set_xticks(range(len(columns)), columns, rotation=30)
    axis.set_yticks(range(len(rows)), rows, fontsize=8)
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if np.isfinite(values[i, j]):
                axis.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", color="white", fontsize=8)
    axis.set_title(title, fontsize=10)
    axis.figure.colorbar(image, ax=axis, fraction=0.046)
