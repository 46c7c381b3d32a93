"""A behaviour-cloned latent policy from state observations, as the starting point of PPO (LAPO's Stage 3).

1. :func:`collect_latent_demos` runs the task's scripted expert with ``obs_type="state"`` and
   renders the front camera at the LAM's image size beside it; the LAM's IDM labels every
   transition, ``z_t = lam.encode(o_t, o_t+1)``, and the decoder's latent range turns ``z_t`` into
   the unit-box action an agent in the latent space would take.
2. :func:`pretrain_actor` regresses those unit latents on the (normalized) states with the PPO
   actor's own mean network, so PPO fine-tunes the cloned policy through the same frozen decoder.
3. With ``regularization_steps`` the same regression (:class:`CloneRegression`) keeps running
   for a few steps after every PPO update, its learning rate falling to zero over
   ``regularization_timesteps``: the demonstrations pull on the actor while PPO improves it, as
   in DAPG's behaviour-cloning term (here alternated with the PPO update, not added to its loss).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd

from latent_gym.config_checks import check_choice, check_int, check_number


@dataclass(frozen=True)
class BCConfig:
    """The expert demonstrations and the regression of the behaviour-cloned latent policy."""

    episodes: int = 50
    """Scripted-expert episodes to label (seeds ``seed`` .. ``seed + episodes - 1``)."""
    noise: float = 0.1
    """Std of the Gaussian noise on the expert's actions (states off the expert's path)."""
    expert_style: str = "fast"
    """Pace of the scripted expert (the pipeline's LAM is trained on ``fast`` episodes)."""
    steps: int = 2000
    """Adam steps of the regression."""
    batch_size: int = 256
    """Minibatch of the regression."""
    learning_rate: float = 1e-3
    """Adam learning rate of the regression."""
    log_std: float = -1.0
    """Log std of the Gaussian actions PPO starts from (std 0.37 keeps the cloned behaviour visible)."""
    critic_warmup: int = 0
    """Env steps at the start of PPO during which only the critic learns: the cloned actor waits
    for a value function of its own behaviour instead of following the untrained critic's
    advantages (one such update took a LiftCube clone from 8/30 to 2/30)."""
    fixed_obs_statistics: bool = True
    """Keep the observation normalization of the demonstration states during PPO. Updated from
    the agent's own rollouts it shifts the cloned actor's inputs: a LiftCube clone whose weights
    were frozen fell from 8/30 to 0/30 in 50k steps of that drift alone."""
    regularization_steps: int = 0
    """Regression steps on the demonstrations after every PPO update (0: PPO alone moves the actor)."""
    regularization_timesteps: int = 200_000
    """Env steps over which the regression's learning rate falls linearly from ``learning_rate`` to 0."""
    seed: int = 50_000
    """First expert seed (apart from the evaluation seeds and the pipeline's recordings)."""

    def __post_init__(self) -> None:
        from latent_gym.envs import EXPERT_STYLES

        for name in ("episodes", "steps", "batch_size"):
            check_int(name, getattr(self, name))
        for name in ("critic_warmup", "regularization_steps"):
            check_int(name, getattr(self, name), 0)
        check_int("regularization_timesteps", self.regularization_timesteps)
        check_number("noise", self.noise, 0.0)
        check_number("learning_rate", self.learning_rate, 0.0)
        check_choice("expert_style", self.expert_style, EXPERT_STYLES)
        if not np.isfinite(self.log_std):
            raise ValueError(f"log_std must be finite, got {self.log_std!r}")


DEMO_FIELDS = ("episodes", "noise", "expert_style", "seed")
"""The ``BCConfig`` fields that choose the demonstrations (the others shape the regression)."""

FIELDS_ADDED = {"critic_warmup": 0, "fixed_obs_statistics": False, "regularization_steps": 0, "regularization_timesteps": 200_000}
"""``BCConfig`` fields added after runs were saved, each with the value that reproduces such a run
(see :func:`latent_gym.rl.ppo.fill_fields_added`)."""


class FixedStatistics(RunningMeanStd):
    """Running statistics that no longer update (VecNormalize still normalizes with them)."""

    def update(self, arr: np.ndarray) -> None:
        pass


def actor_parameters(policy) -> list:
    """The parameters that shape the actor's action distribution (not the critic's)."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]


def collect_latent_demos(
    task_id: str, lam, decoder, config: BCConfig, max_episode_steps: int | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """States (N, state_dim), their IDM latents as unit-box actions (N, d_z), and the expert's success rate."""
    import latent_gym  # noqa: F401  (registers the ids)
    from latent_gym.envs import make_expert

    if not callable(getattr(decoder, "unit_from_latent", None)):
        raise TypeError(
            f"behaviour cloning needs the decoder's latent range (unit_from_latent); {type(decoder).__name__} has none"
        )
    env = gym.make(
        task_id, obs_type="state", render_mode="rgb_array", image_size=lam.image_size, max_episode_steps=max_episode_steps
    )
    states, units, successes = [], [], 0
    try:
        expert = make_expert(env, noise=config.noise, style=config.expert_style)
        for episode in range(config.episodes):
            obs, _ = env.reset(seed=config.seed + episode)
            expert.reset(seed=config.seed + episode)  # its noise too: the same demos on every run
            episode_states, frames = [obs], [env.render()]
            while True:
                obs, _, terminated, truncated, info = env.step(expert(obs))
                episode_states.append(obs)
                frames.append(env.render())
                if terminated or truncated:
                    successes += bool(info["is_success"])
                    break
            video = np.stack(frames)
            latents = np.asarray(lam.encode(video[:-1], video[1:]), dtype=np.float32)
            states.append(np.stack(episode_states[:-1]))
            units.append(decoder.unit_from_latent(latents))
    finally:
        env.close()
    return np.concatenate(states), np.concatenate(units), successes / config.episodes


class CloneRegression:
    """The PPO actor's mean regressed on the demonstrations: unit latents on the states, normalized
    with ``vec_normalize``'s statistics at every call (the inputs the policy sees then).

    With a :class:`~latent_gym.rl.policies.DecodedActorPolicy` it fits the latent layer below the
    decoder copy (the decoder keeps its weights until PPO trains it).
    """

    def __init__(self, policy, vec_normalize, states: np.ndarray, targets: np.ndarray, config: BCConfig):
        import torch

        self.policy, self.vec_normalize, self.states = policy, vec_normalize, states
        self.labels = torch.as_tensor(targets, dtype=torch.float32)
        self.online = callable(getattr(policy, "latent_mean", None))
        head = policy.action_net[0] if self.online else policy.action_net
        self.optimizer = torch.optim.Adam([*policy.mlp_extractor.policy_net.parameters(), *head.parameters()],
                                          lr=config.learning_rate)  # fmt: skip
        self.generator = torch.Generator().manual_seed(config.seed)
        self.batch_size = min(config.batch_size, len(states))

    def latent_mean(self, inputs):
        policy = self.policy
        return policy.latent_mean(inputs) if self.online else policy.get_distribution(inputs).distribution.mean

    def inputs(self):
        import torch

        return torch.as_tensor(self.vec_normalize.normalize_obs(self.states), dtype=torch.float32)

    def fit(self, steps: int, learning_rate: float | None = None, progress: bool = False) -> list[dict]:
        """``steps`` Adam steps on random minibatches (at ``learning_rate`` if given, and after);
        returns the logged records (mean loss every 100 steps and at the last)."""
        import torch

        from latent_gym.training.loop import Schedule, TrainingLoop

        rate = self.optimizer.param_groups[0]["lr"] if learning_rate is None else learning_rate
        inputs = self.inputs()

        def batches():
            while True:
                yield torch.randint(len(inputs), (self.batch_size,), generator=self.generator)

        def loss(batch):
            return torch.nn.functional.mse_loss(self.latent_mean(inputs[batch]), self.labels[batch]), {}

        loop = TrainingLoop(loss, self.optimizer, Schedule.constant(rate), steps=steps, log_every=100,
                            samples_per_step=self.batch_size, progress="behaviour cloning" if progress else None)  # fmt: skip
        loop.run(batches())
        return loop.history

    def mse(self) -> float:
        """The actor mean's MSE over every demonstration."""
        import torch

        with torch.no_grad():
            return float(torch.nn.functional.mse_loss(self.latent_mean(self.inputs()), self.labels))


def regularization_rate(config: BCConfig, num_timesteps: int) -> float:
    """The regression's learning rate after ``num_timesteps`` env steps of PPO (0 once it is over)."""
    return config.learning_rate * max(0.0, 1.0 - num_timesteps / config.regularization_timesteps)


def pretrain_actor(model, vec_normalize, states: np.ndarray, targets: np.ndarray, config: BCConfig) -> float:
    """Fit the PPO actor's mean to ``targets`` on ``states``; returns the final training MSE.

    ``vec_normalize``'s observation statistics start from the demonstration states (and stay
    there with ``config.fixed_obs_statistics``, else keep updating during PPO as in the other
    settings), and the regression sees the states normalized with them, exactly as the policy
    will. The action log std is set to ``config.log_std``; the critic is left as initialized.
    """
    import torch

    rms = (FixedStatistics if config.fixed_obs_statistics else RunningMeanStd)(shape=states.shape[1:])
    rms.mean, rms.var, rms.count = states.mean(0), states.var(0), float(len(states))
    vec_normalize.obs_rms = rms
    regression = CloneRegression(model.policy, vec_normalize, states, targets, config)
    regression.fit(config.steps)
    with torch.no_grad():
        model.policy.log_std.fill_(config.log_std)
    return regression.mse()
