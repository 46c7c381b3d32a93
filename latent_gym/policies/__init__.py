"""Policies that learn from latent actions: the paper's Stage II (a backbone fine-tuned on latent
actions of action-free video) and Stage III (physical action heads on few labelled demos), with
its integration strategies (scratch, DAP, LAP, JAP, JAP-DAP, JAP-LAP).

    result = train_policy(TrainPolicyConfig(strategy="lap", videos="runs/videos", lam="runs/lam",
                                            demos="runs/demos", out="runs/policy"))
    policy = load_policy("runs/policy")
    action, _ = policy.predict(obs, deterministic=True)       # stable-baselines3's signature
"""

from latent_gym.policies.config import HEAD_LAYOUTS, PolicyConfig, StageConfig
from latent_gym.policies.modeling import LatentAgent, Policy, load_policy
from latent_gym.policies.strategies import STRATEGIES, Strategy
from latent_gym.policies.strategy_training import TrainPolicyConfig, TrainPolicyResult, train_policy
from latent_gym.policies.training import StageResult, train_stage

__all__ = [
    "HEAD_LAYOUTS",
    "STRATEGIES",
    "LatentAgent",
    "Policy",
    "PolicyConfig",
    "StageConfig",
    "StageResult",
    "Strategy",
    "TrainPolicyConfig",
    "TrainPolicyResult",
    "load_policy",
    "train_policy",
    "train_stage",
]
