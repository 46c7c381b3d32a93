"""The paper's latent action integration strategies, plus the no-latent baseline, by name.

| strategy | pretraining (what it reads) | final head | taken from pretraining | final losses |
|---|---|---|---|---|
| ``scratch`` | none | action | nothing | L_act |
| ``dap`` | Stage II: L_latent on videos | action (new) | backbone | L_act |
| ``lap`` | Stage II: L_latent on videos | latent-action | backbone + latent head | L_act |
| ``jap`` | none (one stage) | joint | nothing | L_latent (videos) + L_act (demos) |
| ``jap-dap`` | JAP: L_latent + L_act | action (new) | backbone | L_act |
| ``jap-lap`` | JAP: L_latent + L_act | latent-action (new) | backbone | L_act |
| ``video-dap`` | video pretraining: L_frame on the videos (no latents) | action (new) | backbone | L_act |

``video-dap`` is a control beyond the paper: Stage II on the same action-free videos with an
objective that uses no latent actions (predicting the next frame at low resolution), then
Stage III like DAP. DAP against it separates "latent actions help" from "any pretraining on these
videos helps".

An entry is everything the rest of the library knows about a strategy: ``train_policy`` trains
it from the entry, a study plans its stages from it (sharing what its pretraining shares) and
the report places it beside the paper by its label, family and paper column. Adding a strategy
with an existing head is one ``STRATEGIES.add``.
"""

from __future__ import annotations

from dataclasses import dataclass

from latent_gym.registry import Registry


@dataclass(frozen=True)
class Pretraining:
    """The model a strategy's final stage starts from, and the run that trains it. Strategies with
    equal pretraining share one model: a study trains it once per LAM and seed."""

    title: str
    """What stage names and errors call it (``Stage II``, ``JAP``)."""
    trained_by: str
    """The strategy whose run trains it: a study's stage that trains it names this strategy, so it is
    part of that stage's cache key."""
    head: str | None = None
    """Its head when trained alone (``train_policy(..., pretrain_only=True)``, a study's ``pretrain``
    stage); None: it is ``trained_by``'s final model (a study's ``policy`` stage of that strategy)."""
    losses: tuple[str, ...] = ()
    """Its losses when trained alone."""

    @property
    def alone(self) -> bool:
        return self.head is not None

    def layout(self) -> tuple[str, tuple[str, ...]]:
        """(head, losses) of the pretrained model."""
        if self.alone:
            return self.head, self.losses
        by = STRATEGIES[self.trained_by]
        return by.head, by.losses


STAGE_II = Pretraining("Stage II", "dap", head="latent", losses=("latent",))
"""Stage II alone: backbone + latent head, L_latent on the annotated videos (one model serves DAP and LAP)."""
JAP_MODEL = Pretraining("JAP", "jap")
"""A JAP policy (one model serves JAP-DAP and JAP-LAP)."""
VIDEO_MODEL = Pretraining("video pretraining", "video-dap", head="frame", losses=("frame",))
"""The control's pretraining: backbone + frame head, L_frame (next frame) on the action-free videos."""


@dataclass(frozen=True)
class Strategy:
    name: str
    label: str
    """How reports and the paper name it (``JAP-DAP``)."""
    pretraining: Pretraining | None
    """What the final stage starts from; None: it starts from scratch."""
    head: str
    """Head layout of the final policy (:data:`~latent_gym.policies.config.HEAD_LAYOUTS`)."""
    inherit: tuple[str, ...]
    """Modules copied from the pretrained model into the final one."""
    losses: tuple[str, ...]
    """Losses of the final stage."""
    summary: str
    family: str | None = None
    """Its family in the paper's ranking (``latent_gym.study.paper.FAMILY_RANKING``: JAP > LAP > DAP); None: not ranked."""
    paper_column: int | None = None
    """Its column in the paper's Table main_results (``latent_gym.study.paper.DESIGN_I``); None: not in the paper."""
    proxy_study: bool = False
    """Its policies are the points of the proxy-metric correlation and the normalization gap (the paper's DAP and LAP)."""

    @property
    def uses_latents(self) -> bool:
        """It learns from a LAM's latent actions (in its final stage or its pretraining)."""
        pretraining_losses = self.pretraining.layout()[1] if self.pretraining is not None else ()
        return "latent" in self.losses or "latent" in pretraining_losses

    @property
    def videos(self) -> str | None:
        """What it reads of the action-free videos: ``annotation`` (their latent actions),
        ``recording`` (their frames alone), or None (demos only)."""
        if self.uses_latents:
            return "annotation"
        return "recording" if self.pretraining is not None else None

    @property
    def budgets(self) -> tuple[str, ...]:
        """The study budgets (``pretrain``, ``final``) its final stage runs: the first gives the
        settings, all of them together the optimizer steps. A stage that learns from the videos
        like Stage II does (JAP's one stage) runs ``pretrain`` and ``final``: it gets the steps of
        JAP-DAP's two stages together (step-matched); every other final stage runs ``final``."""
        return ("pretrain", "final") if "latent" in self.losses else ("final",)


STRATEGIES: Registry[Strategy] = Registry("strategy", Strategy)

for _strategy in (
    Strategy(
        "scratch", "scratch", None, "action", (), ("act",), "no latent actions: backbone and action head on the labelled demos"
    ),
    Strategy(
        "dap",
        "DAP",
        STAGE_II,
        "action",
        ("backbone",),
        ("act",),
        "Stage II backbone, latent head removed, a new action head on h_t",
        family="DAP",
        paper_column=0,
        proxy_study=True,
    ),
    Strategy(
        "lap",
        "LAP",
        STAGE_II,
        "latent-action",
        ("backbone", "latent_head"),
        ("act",),
        "Stage II backbone and latent head, an action head on ẑ_t",
        family="LAP",
        paper_column=1,
        proxy_study=True,
    ),
    Strategy(
        "jap",
        "JAP",
        None,
        "joint",
        (),
        ("latent", "act"),
        "one head predicts [z_t, a_t] from h_t; L_latent on videos + L_act on demos",
        family="JAP",
        paper_column=2,
    ),
    Strategy(
        "jap-dap",
        "JAP-DAP",
        JAP_MODEL,
        "action",
        ("backbone",),
        ("act",),
        "JAP backbone, its head discarded, a new DAP head",
        family="JAP",
        paper_column=3,
    ),
    Strategy(
        "jap-lap",
        "JAP-LAP",
        JAP_MODEL,
        "latent-action",
        ("backbone",),
        ("act",),
        "JAP backbone, its head discarded, a new LAP head",
        family="JAP",
        paper_column=4,
    ),
    Strategy(
        "video-dap",
        "video-pretraining control",
        VIDEO_MODEL,
        "action",
        ("backbone",),
        ("act",),
        "control: backbone pretrained to predict the next frame of the same videos (no latent actions), a new action head",
    ),
):
    STRATEGIES.add(_strategy.name, _strategy)
