"""The paper's four proxy metrics of a LAM on recorded transitions, and their Markdown table.

Probes are fitted on the latents of the training transitions and reported on the held-out
ones; SSIM gain and MSE gain are aggregated over the held-out transitions whose frames differ:
the tables lead with the pooled gain (summed numerators over summed denominators, which one
near-static pair cannot wreck) and give the per-pair mean and median beside it (see
:mod:`latent_gym.metrics.gains`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from latent_gym.metrics.composite import composite_score
from latent_gym.metrics.gains import GAIN_KEYS, gain_aggregates
from latent_gym.metrics.probes import fit_probes

METRIC_COLUMNS = (
    ("linear_probe", "Linear probe ↓"),
    ("mlp_probe", "MLP probe ↓"),
    ("ssim_gain", "SSIM gain ↑"),
    (("ssim_gain_mean", "ssim_gain_median"), "SSIM gain per-pair mean / median"),
    ("mse_gain", "MSE gain ↑"),
    (("mse_gain_mean", "mse_gain_median"), "MSE gain per-pair mean / median"),
    ("composite", "Composite ↑"),
)
"""(result key, or keys shown as "a / b" in one cell; column title). "SSIM gain" and "MSE gain"
are the pooled gains, which the composite is made of."""


def lam_components(lam) -> dict[str, str] | None:
    """The LAM's resolved frozen components (``resolved_components``, e.g. a random-conv
    stand-in for DINOv2), or None for a LAM that does not say."""
    components = getattr(lam, "resolved_components", None)
    return None if components is None else dict(components)


def proxy_metrics(lam, train, val, batch_size: int = 64, seed: int = 0, progress: Callable | None = None) -> dict:
    """Linear probe, MLP probe, SSIM gain, MSE gain and their composite for one LAM.

    Args:
        lam: a latent action model; one without an FDM (``can_predict`` False) gets probes only
            (gains and composite are None).
        train, val: transitions with ``obs``, ``actions``, ``next_obs`` arrays (e.g.
            :class:`latent_gym.data.Transitions` of the train and held-out episodes).
        progress: called with the number of transitions processed after every batch.
    """
    for name, part in (("train", train), ("val", val)):
        if len(part.obs) < 1:
            raise ValueError(f"the {name} transitions are empty: record more episodes")
        if part.actions is None:
            raise ValueError(
                f"the {name} transitions have no actions (an action-free recording, collected with --strip-actions): "
                "the probes need them"
            )
    from latent_gym.scoring import score_transitions

    train_latents = score_transitions(
        lam, train.obs, train.next_obs, predict=False, batch_size=batch_size, progress=progress
    ).latents
    val_latents = score_transitions(lam, val.obs, val.next_obs, predict=False, batch_size=batch_size, progress=progress).latents
    result: dict = dict(fit_probes(train_latents, train.actions, val_latents, val.actions, seed=seed))
    result.update(train_pairs=int(len(train.obs)), val_pairs=int(len(val.obs)), components=lam_components(lam))
    if not getattr(lam, "can_predict", False):
        result.update(dict.fromkeys(GAIN_KEYS), composite=None, identical_frame_pairs=None)
        return result
    gains = score_transitions(lam, val.obs, val.next_obs, latents=val_latents, batch_size=batch_size, progress=progress).gains
    aggregates = gain_aggregates(gains)
    aggregates.pop("scored")
    result["identical_frame_pairs"] = aggregates.pop("excluded")
    result.update(aggregates)
    result["composite"] = composite_score(result["ssim_gain"], result["mse_gain"], result["mlp_probe"], result["linear_probe"])
    return result


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.4f}"


def metric_cell(result: dict, key) -> str:
    """One table cell: ``key`` of ``result``, or keys (a tuple) shown as "a / b"."""
    keys = key if isinstance(key, tuple) else (key,)
    return " / ".join(_cell(result.get(name)) for name in keys)


def markdown_table(results: dict[str, dict]) -> str:
    """One row per checkpoint (name -> proxy_metrics result): the paper's four metrics, the gains'
    per-pair mean / median beside the pooled gains, the composite, the held-out pairs and the
    frozen components the LAM ran (so a random-conv "dino" model is never read as DINOv2)."""
    from latent_gym.lam.config import describe_components

    header = (
        "| Checkpoint | "
        + " | ".join(title for _, title in METRIC_COLUMNS)
        + " | Held-out pairs (identical) | Frozen components |"
    )
    rule = "|" + "---|" * (len(METRIC_COLUMNS) + 3)
    rows = [header, rule]
    for name, result in results.items():
        cells = [metric_cell(result, key) for key, _ in METRIC_COLUMNS]
        identical = result.get("identical_frame_pairs")
        pairs = f"{result.get('val_pairs', 'n/a')} ({'n/a' if identical is None else identical})"
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {pairs} | {describe_components(result.get('components'))} |")
    return "\n".join(rows)
