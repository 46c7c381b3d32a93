"""``latent-gym train-policy``: a policy from latent actions by one of the integration strategies.

``--videos`` is an annotated action-free set (``latent-gym annotate``), ``--demos`` a small
action-labelled recording; ``--policy.*`` sets the architecture, ``--stage.*`` the final stage and
``--pretrain.*`` the pretraining stage (Stage II or the JAP model).
"""

from __future__ import annotations

import tyro

from latent_gym.policies.config import DERIVED_FIELDS, PolicyConfig
from latent_gym.policies.strategy_training import TrainPolicyConfig, train_policy

Config = TrainPolicyConfig

FLAGS = {
    TrainPolicyConfig: {
        "strategy": tyro.conf.arg(aliases=("-s",)),
    },
    PolicyConfig: {name: tyro.conf.Suppress for name in DERIVED_FIELDS},
}


def run(config: TrainPolicyConfig) -> int:
    result = train_policy(config)
    for name, stage in (("pretraining", result.pretraining), ("final stage", result.final)):
        if stage is None:
            continue
        losses = ", ".join(f"{k} {v:.4f}" for k, v in stage.final.items() if k.endswith(("mse", "ce")) or k == "loss")
        print(f"{result.strategy} {name}: {stage.steps} steps done, {stage.samples_per_s:.0f} samples/s; {losses}")
    print(f"policy: {result.out}")
    return 0
