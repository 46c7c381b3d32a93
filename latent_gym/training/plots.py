"""Training-curve PNG from the metric history (matplotlib with the headless Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path


def _series(history: list[dict], split: str, key: str) -> tuple[list[int], list[float]]:
    steps, values = [], []
    for record in history:
        value = record.get(key)
        if record.get("split") == split and isinstance(value, (int, float)) and math.isfinite(value):
            steps.append(record["step"])
            values.append(value)
    return steps, values


def plot_training_curve(history: list[dict], path: Path, title: str = "") -> Path:
    """Loss (train and validation) on the left, validation SSIM/MSE gain on the right."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    figure, (loss_axis, gain_axis) = plt.subplots(1, 2, figsize=(10, 3.8))
    for split, key, style in (
        ("train", "loss", "-"),
        ("train", "recon_loss", ":"),
        ("val", "loss", "o-"),
        ("val", "recon_loss", "s--"),
    ):
        steps, values = _series(history, split, key)
        if steps:
            loss_axis.plot(steps, values, style, label=f"{split} {key}", markersize=3)
    loss_axis.set_xlabel("step")
    loss_axis.set_ylabel("loss")
    plotted = [v for line in loss_axis.get_lines() for v in line.get_ydata()]
    if plotted and min(plotted) > 0:
        loss_axis.set_yscale("log")
    loss_axis.grid(alpha=0.3)
    for key, style in (("ssim_gain", "o-"), ("mse_gain", "s-")):
        steps, values = _series(history, "val", key)
        if steps:
            gain_axis.plot(steps, values, style, label=f"val {key}", markersize=3)
    gain_axis.axhline(0.0, color="grey", linewidth=0.8)
    gain_axis.set_xlabel("step")
    gain_axis.set_ylabel("gain over copying o_t")
    gain_axis.grid(alpha=0.3)
    for axis in (loss_axis, gain_axis):
        if any(not line.get_label().startswith("_") for line in axis.get_lines()):
            axis.legend(fontsize=8)
    if title:
        figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp.png")
    figure.savefig(tmp, dpi=100)
    plt.close(figure)
    tmp.replace(path)
    return path
