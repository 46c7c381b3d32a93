"""``latent-gym annotate``: label an action-free recording with a frozen LAM's latent actions (Stage II).

Writes ``--out/annotation.json`` and one ``latents/<episode>.npy`` per episode (float32
(T, d_z), z_t = IDM(o_t, o_t+1)); see :mod:`latent_gym.data.annotation`. ``--resume`` continues
an interrupted run with the same recording and LAM.
"""

from __future__ import annotations

import tyro

from latent_gym.data.annotation import AnnotateConfig, annotate

Config = AnnotateConfig

FLAGS = {AnnotateConfig: {"show_progress": tyro.conf.arg(aliases=("--progress",))}}  # so --no-progress, as in every command


def run(config: AnnotateConfig) -> int:
    result = annotate(config)
    print(f"labelled {result.labelled} episode(s), {result.skipped} already labelled; latents in {config.out}")
    return 0
