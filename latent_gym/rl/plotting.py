"""The training report of an RL run: success-rate curve PNG and results.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def save_training_report(
    curve: list[tuple[int, float]],
    final_success_rate: float,
    out: Path,
    title: str,
    extra: dict[str, Any],
    label: str = "training episodes (rolling)",
) -> Path:
    """Write ``training_curve.png`` (success rate vs timesteps, the line named ``label``) and ``results.json`` under ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    figure, axis = plt.subplots(figsize=(6, 3.4))
    if curve:
        steps, rates = zip(*curve)
        axis.plot(steps, rates, label=label)
    axis.axhline(final_success_rate, color="tab:green", linestyle="--", label=f"final eval {final_success_rate:.2f}")
    axis.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    axis.set_title(title, fontsize=9)
    axis.legend(fontsize=8)
    figure.tight_layout()
    png = out / "training_curve.png"
    figure.savefig(png, dpi=100)
    plt.close(figure)
    results = {"final_success_rate": final_success_rate, "curve": [list(point) for point in curve], **extra}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    return png
