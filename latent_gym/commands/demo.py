"""``latent-gym demo``: the whole pipeline on an embedded default, in a few minutes on a CPU.

collect expert episodes -> train a small LAPO -> fit a latent-to-action decoder -> score the LAM
inside an env loop (:func:`latent_gym.pipeline.run_pipeline`: cached stages under OUT/stages/,
run by the study's runner) -> proxy-metric table, predicted-vs-real frames PNG and a Markdown
summary (:func:`latent_gym.pipeline.write_summary`). Rerunning the same command reuses the
finished stages and resumes a stopped one (the recorded episodes, the training steps done).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from latent_gym.pipeline import PipelineConfig, PipelineFailed, run_pipeline, write_summary


@dataclass(frozen=True)
class Config:
    """The main job on its embedded default: record, train, fit, score, summarize."""

    out: str = "runs/demo"
    """Output folder: stages/ (the cache), data/, lam/, decoder/ (links into it), proxy_metrics.json,
    env_loop_metrics.json, predictions.png, summary.md."""
    pipeline: Annotated[PipelineConfig, tyro.conf.OmitArgPrefixes] = PipelineConfig()
    """What the pipeline builds (its flags stand at the top level: ``--episodes``, ``--steps``, ...)."""


FLAGS = {PipelineConfig: {"score": tyro.conf.Suppress}}  # the summary needs the scores


def run(config: Config) -> int:
    try:
        result = run_pipeline(config.pipeline, config.out)
    except PipelineFailed as error:
        print(f"latent-gym demo: error: {error}", file=sys.stderr)
        return 1
    summary, png = write_summary(config.pipeline, result, config.out)
    print("\n" + summary)
    print(f"wrote {Path(config.out) / 'summary.md'}, {png}, {Path(config.out) / 'proxy_metrics.json'}")
    return 0
