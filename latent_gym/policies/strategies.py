"""The paper's latent action integration strategies, plus the no-latent baseline, by name.

| strategy | pretraining (what it reads) | final head | taken from pretraining | final losses |
|---|---|---|---|---|
| ``scratch`` | none | action | nothing | L_act |
| ``dap`` | Stage II: L_latent on videos | action (new) | backbone | L_act |
| ``lap`` | Stage II: L_latent on videos | latent-action | backbone + latent head | L_act |
| ``jap`` | none (one stage) | joint | nothing | L_latent (videos) + L_act (demos) |
| ``jap-dap`` | JAP: L_latent + L_act | action (new) | backbone | L_act |
| ``jap-lap`` | JAP: L_latent + L_act | latent-action (new) | backbone | L_act |
"""

from __future__ import annotations

from dataclasses import dataclass

from latent_gym.registry import Registry


@dataclass(frozen=True)
class Strategy:
    name: str
    pretraining: str | None
    """``"latent"`` (Stage II), ``"joint"`` (a JAP model) or None."""
    head: str
    """Head layout of the final policy (:data:`~latent_gym.policies.config.HEAD_LAYOUTS`)."""
    inherit: tuple[str, ...]
    """Modules copied from the pretrained model into the final one."""
    losses: tuple[str, ...]
    """Losses of the final stage."""
    summary: str

    @property
    def uses_latents(self) -> bool:
        return self.pretraining is not None or "latent" in self.losses


STRATEGIES: Registry[Strategy] = Registry("strategy", Strategy)

for _strategy in (
    Strategy("scratch", None, "action", (), ("act",), "no latent actions: backbone and action head on the labelled demos"),
    Strategy(
        "dap", "latent", "action", ("backbone",), ("act",), "Stage II backbone, latent head removed, a new action head on h_t"
    ),
    Strategy(
        "lap",
        "latent",
        "latent-action",
        ("backbone", "latent_head"),
        ("act",),
        "Stage II backbone and latent head, an action head on ẑ_t",
    ),
    Strategy(
        "jap", None, "joint", (), ("latent", "act"), "one head predicts [z_t, a_t] from h_t; L_latent on videos + L_act on demos"
    ),
    Strategy("jap-dap", "joint", "action", ("backbone",), ("act",), "JAP backbone, its head discarded, a new DAP head"),
    Strategy("jap-lap", "joint", "latent-action", ("backbone",), ("act",), "JAP backbone, its head discarded, a new LAP head"),
):
    STRATEGIES.add(_strategy.name, _strategy)
