"""Study test helpers: a micro spec on the fake pixel env (no MuJoCo), counted stage calls, and
the result columns two runs of one spec must agree on."""

from __future__ import annotations

import math
from pathlib import Path

MICRO = """
name = "micro"
description = "one LAM, scratch / DAP / LAP on the fake pixel env"

[tasks]
envs = ["fakes.envs:FakePixels-v0"]

[axes]
regularizer = { vae = [1e-7] }
latent_dim = [4]
strategy = ["scratch", "dap", "lap"]

[[grids]]
name = "main"
correlation = true

[collect]
videos = 4
demos = 2
probe = 4
image_size = 16

[lam]
width = 8
depth = 2

[lam_training]
steps = 3
batch_size = 8
val_every = 0
save_every = 0
val_samples = 8
log_every = 1

[score]
batch_size = 16

[policy]
width = 4
feature_dim = 16
head_hidden = [16]
text_dim = 8
chunk_size = 2

[pretrain]
steps = 3
batch_size = 8
warmup_steps = 0
log_every = 1

[final]
steps = 3
batch_size = 8
warmup_steps = 0
log_every = 1

[eval]
episodes = 2
num_envs = 1
vectorization_mode = "sync"
"""

COMPARED = ("cell", "linear_probe", "mlp_probe", "ssim_gain", "mse_gain", "composite", "success", "n_episodes", "done")
"""Result columns that must agree between runs of the same spec (seconds differ)."""


def micro_spec(extra: str = "", **replace: str):
    """The micro spec, with whole TOML lines replaced (``{'strategy = ...': 'strategy = ...'}``)
    and ``extra`` TOML (more tables) appended."""
    from latent_gym.study import spec_from_text

    text = MICRO
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return spec_from_text(text + extra, "micro.toml")


def quiet(_line: str) -> None:
    pass


def compared_rows(root: Path) -> dict[str, tuple]:
    """Cell -> its COMPARED result values (rounded, NaN as None), from the stage records in ``root``."""
    from latent_gym.study import cell_rows

    def value(item):
        if isinstance(item, bool) or not isinstance(item, float):
            return item
        return None if math.isnan(item) else round(item, 6)

    return {row["cell"]: tuple(value(row[column]) for column in COMPARED) for row in cell_rows(root)}


class StageCalls:
    """Counts calls of every stage function (``monkeypatch``-installed wrappers)."""

    def __init__(self, monkeypatch, stop: tuple[str, int] | None = None) -> None:
        from latent_gym.study import stages

        self.counts: dict[str, int] = {}
        self.stop = stop
        originals = dict(stages.STAGE_FUNCTIONS)
        for kind, function in originals.items():
            monkeypatch.setitem(stages.STAGE_FUNCTIONS, kind, self._wrap(kind, function))

    def _wrap(self, kind, function):
        def counted(context):
            self.counts[kind] = self.counts.get(kind, 0) + 1
            result = function(context)
            if self.stop == (kind, self.counts[kind]):
                # Killed after the work but before the stage was marked done: the worst moment.
                raise KeyboardInterrupt(f"stopped in {kind} #{self.counts[kind]}")
            return result

        return counted

    @property
    def total(self) -> int:
        return sum(self.counts.values())
