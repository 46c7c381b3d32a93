"""The paper's latent action integration strategies, plus the no-latent baseline, by name.

| strategy | pretraining (what it reads) | final head | taken from pretraining | final losses |
|---|---|---|---|---|
| ``scratch`` | none | action | nothing | L_act |
| ``dap`` | Stage II: L_latent on videos | action (new) | backbone | L_act |
| ``lap`` | Stage II: L_latent on videos | latent-action | backbone + latent head | L_act |
| ``jap`` | none (one stage) | joint | nothing | L_latent (videos) + L_act (demos) |
| ``jap-dap`` | JAP: L_latent + L_act | action (new) | backbone | L_act |
| ``jap-lap`` | JAP: L_latent + L_act | latent-action (new) | backbone | L_act |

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
        return self.pretraining is not None or "latent" in self.losses

    @property
    def budget(self) -> str:
        """The study's budget of its final stage: ``pretrain`` where that stage learns from the
        videos like Stage II does (JAP's one stage), else ``final``."""
        return "pretrain" if "latent" in self.losses else "final"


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
):
    STRATEGIES.add(_strategy.name, _strategy)
