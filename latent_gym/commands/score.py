"""`latent-gym score`: the paper's proxy metrics of one or several LAM checkpoints on a dataset.

Prints a Markdown table with one row per checkpoint, the frozen components each LAM ran
included, and, with --json, writes the numbers; a rerun with the same --json skips the
checkpoints already scored with the same settings (unless --force). What is measured and how:
:mod:`latent_gym.scoring.proxies`.
"""

from __future__ import annotations

import tyro

from latent_gym.scoring.proxies import ScoreConfig, score_checkpoints

Config = ScoreConfig

FLAGS = {ScoreConfig: {"settings": tyro.conf.OmitArgPrefixes}}  # --val-fraction, --max-pairs, ... as before


def run(config: ScoreConfig) -> int:
    from latent_gym.metrics import markdown_table

    print(markdown_table(score_checkpoints(config)))
    return 0
