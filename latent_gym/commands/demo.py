"""``latent-gym demo``: the whole pipeline on an embedded default, in a few minutes on a CPU.

collect expert episodes -> train a small LAPO -> fit a latent-to-action decoder -> score the LAM
inside an env loop (:func:`latent_gym.pipeline.run_pipeline`) -> proxy-metric table,
predicted-vs-real frames PNG and a Markdown summary. Every stage resumes: rerunning the same
command keeps the recorded episodes and the training steps already done.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from latent_gym.pipeline import PipelineConfig, run_pipeline


@dataclass(frozen=True)
class Config:
    """The main job on its embedded default: record, train, fit, score, summarize."""

    out: str = "runs/demo"
    """Output folder: data/, lam/, decoder/, proxy_metrics.json, env_loop_metrics.json, predictions.png, summary.md."""
    pipeline: Annotated[PipelineConfig, tyro.conf.OmitArgPrefixes] = PipelineConfig()
    """What the pipeline builds (its flags stand at the top level: ``--episodes``, ``--steps``, ...)."""


FLAGS = {PipelineConfig: {"score": tyro.conf.Suppress}}  # the summary needs the scores


def plot_predictions(lam, data: Path, out: Path, count: int = 6, seed: int = 0) -> Path:
    """PNG grid of held-out o_t, real o_t+1, the FDM's prediction and the error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latent_gym.data import load_transitions

    transitions = load_transitions(data, split="val", seed=seed)
    moving = np.flatnonzero(np.any(transitions.obs != transitions.next_obs, axis=(1, 2, 3)))
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(moving, size=min(count, len(moving)), replace=False))
    obs, next_obs = transitions.obs[index], transitions.next_obs[index]
    predicted = lam.predict(obs, lam.encode(obs, next_obs))
    columns = [
        ("o_t", obs / 255.0),
        ("real o_t+1", next_obs / 255.0),
        ("predicted o_t+1", predicted),
        ("|error| x4", np.clip(4 * np.abs(predicted - next_obs / 255.0), 0, 1)),
    ]
    figure, axes = plt.subplots(len(index), len(columns), figsize=(2.2 * len(columns), 2.2 * len(index)), squeeze=False)
    for row in range(len(index)):
        for column, (title, images) in enumerate(columns):
            axes[row, column].imshow(images[row])
            axes[row, column].set_axis_off()
            if row == 0:
                axes[row, column].set_title(title, fontsize=9)
    figure.tight_layout()
    path = out / "predictions.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _summary_markdown(config: PipelineConfig, table: str, loop: list[dict], decoder_report: dict) -> str:
    from latent_gym.metrics.proxy import metric_cell

    episodes = [entry for entry in loop if "probes" not in entry]
    probes = next(entry["probes"] for entry in loop if "probes" in entry)
    gain_columns = ("ssim_gain", ("ssim_gain_mean", "ssim_gain_median"), "mse_gain", ("mse_gain_mean", "mse_gain_median"))
    rows = [
        "| Episode | Steps | Scored | Identical frames | SSIM gain | SSIM gain per-pair mean / median | MSE gain | "
        "MSE gain per-pair mean / median | Success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for number, entry in enumerate(episodes):
        gains = " | ".join(metric_cell(entry, key) for key in gain_columns)
        rows.append(
            f"| {number} | {entry['steps']} | {entry['scored_steps']} | {entry['identical_frame_steps']} | "
            f"{gains} | {entry['is_success']} |"
        )
    probe_line = (
        "Probes on the loop's own (z, a) pairs: need 2 scored episodes or more (whole episodes are held out)."
        if probes is None
        else f"Probes on the loop's own (z, a) pairs ({probes['probe_train_pairs']} to fit, {probes['probe_held_out_pairs']} "
        f"of {probes['probe_held_out_episodes']} held-out episode(s); few pairs, so a rough figure): "
        f"linear {probes['linear_probe']:.4f}, MLP {probes['mlp_probe']:.4f} (held-out MSE)."
    )
    val = decoder_report.get("val") or {}
    return "\n".join(
        [
            f"# latent-gym demo: {config.env}",
            "",
            f"LAPO + {config.regularizer}, d_z={config.latent_dim}, {config.steps} steps on {config.episodes} noisy-expert episodes "
            f"at {config.image_size}x{config.image_size}.",
            "",
            "## Proxy metrics on held-out episodes (`latent-gym score`)",
            "",
            "SSIM gain and MSE gain are pooled (summed numerators over summed denominators, robust to near-static "
            "pairs; the composite uses them), with the per-pair mean / median beside them.",
            "",
            table,
            "",
            "## Scored inside the env loop (`ScoreLatentActions`)",
            "",
            *rows,
            "",
            probe_line,
            "",
            "## Latent-to-action decoder (`latent-gym fit-decoder`)",
            "",
            f"Held-out physical-action MSE: {val.get('mse', float('nan')):.4f} "
            f"(predicting the mean action: {decoder_report.get('val_mean_action_mse') or float('nan'):.4f}).",
            "",
            "![predicted vs real next frames](predictions.png)",
            "",
        ]
    )


def run(config: Config) -> int:
    from latent_gym.decoders import read_decoder_info
    from latent_gym.lam import load
    from latent_gym.metrics.proxy import markdown_table

    result = run_pipeline(config.pipeline, config.out)
    out = Path(config.out)
    table = markdown_table(result.proxy_metrics["results"])
    png = plot_predictions(load(result.lam), result.data, out, seed=config.pipeline.seed)
    decoder_report = read_decoder_info(result.decoder)["extra"]["report"]
    summary = _summary_markdown(config.pipeline, table, result.env_loop, decoder_report)
    (out / "summary.md").write_text(summary)
    print("\n" + summary)
    print(f"wrote {out / 'summary.md'}, {png}, {out / 'proxy_metrics.json'}")
    return 0
