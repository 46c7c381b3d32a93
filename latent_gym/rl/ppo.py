"""PPO from state observations in a task's physical or latent action space, everything else equal.

The three settings of ``benchmarks/rl_latent_vs_physical.py`` and ``examples/ppo_latent.py``:

- ``physical``: the task's own 7-D end-effector actions;
- ``latent``: the unit box of a LAM's latent space, decoded by a frozen decoder in one batch for
  all sub-envs (:class:`~latent_gym.rl.vec_env.LatentActionVecEnv`);
- ``latent-bc``: the same latent space, with the actor's mean network first fitted by behaviour
  cloning on expert states labelled with the LAM's IDM latents (:mod:`latent_gym.rl.bc`), LAPO's
  Stage 3 on state observations, decoder frozen;
- ``latent-bc-online``: the same cloned latent policy with the decoder trained online: the actor's
  head is the latent layer followed by a trainable copy of the decoder
  (:class:`~latent_gym.rl.policies.DecodedActorPolicy`), acting on the physical env.

The env side is the same everywhere: ``obs_type="state"`` (proprioception plus the task's
objects; no rendering on the step path), ``num_envs`` sub-envs in an SB3 ``DummyVecEnv``, then
``VecNormalize`` (observations and rewards).

Two options reshape the space the agent explores (docs/latent-action-spaces.md, "Latent action
spaces built for control"): ``PPOConfig.latent_box="pca"`` has the frozen-decoder spaces act in a
:class:`~latent_gym.decoders.LatentBasis` fitted to the annotated expert latents (the cloning's
demonstrations) instead of the decoder's unit box, and ``PPOConfig.hold_steps`` holds every
action for several env steps (:class:`~latent_gym.wrappers.HoldAction`), in any space; budgets,
evaluations and curves then still count env steps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from latent_gym.config_checks import check_choice, check_int, check_number, config_from_dict, is_int, is_number

SPACES = ("physical", "latent", "latent-bc", "latent-bc-online")
"""Where the agent acts; the ``latent-bc`` ones start from behaviour-cloned actor weights."""
FROZEN_DECODER_SPACES = ("latent", "latent-bc")
"""The settings that act in the latent box through a frozen decoder."""
LATENT_BOXES = ("unit", "pca")
"""``PPOConfig.latent_box``: the decoder's unit box, or a LatentBasis fitted to the annotated latents."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (stable-baselines3 names) and the training envs' shape.

    Starting point: rl-baselines3-zoo's tuned MuJoCo entries for PPO (``hyperparams/ppo.yml``:
    ``normalize: true``, ``n_steps`` 512 per env, ``batch_size`` up to 256, ``gae_lambda``
    0.9-0.95, ``gamma`` 0.98-0.99, ``n_epochs`` 10-20, ``net_arch`` 256 x 256 with ReLU and
    ``ortho_init: False``), then measured on FrankaLiftCube (docs/latent-action-spaces.md): 8
    sub-envs x 128 steps, 8 epochs, ``gamma`` and ``gae_lambda`` 0.9 (a 10-step horizon for a dense
    reward; the fast scripted expert needs 13 steps) and 50-step episodes reach a grasp in about
    half the env steps that 4 x 256, 0.98/0.95 and 100-step episodes need.
    """

    num_envs: int = 8
    """Sub-envs stepped together (SB3 DummyVecEnv; state observations need no subprocesses)."""
    n_steps: int = 128
    """Rollout steps per sub-env between updates (1024 transitions per update with 8 sub-envs)."""
    batch_size: int = 256
    """Minibatch size of the PPO epochs."""
    n_epochs: int = 8
    """Passes over each rollout."""
    learning_rate: float = 3e-4
    """Adam learning rate (actor and critic)."""
    gamma: float = 0.9
    """Discount factor (also VecNormalize's for the reward scale)."""
    gae_lambda: float = 0.9
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO ratio clipping."""
    ent_coef: float = 0.0
    """Entropy bonus."""
    target_kl: float | None = None
    """Stop an update's epochs early once the approximate KL to the rollout policy exceeds 1.5x this (SB3); None: never."""
    log_std_init: float = -1.0
    """Initial log std of the Gaussian actions (std 0.37 in the [-1, 1] box; std 1 tips the hand over at random);
    with ``use_sde``, of the weights that map the actor's features to the noise."""
    use_sde: bool = False
    """Generalized state-dependent exploration (SB3's gSDE): noise that is a function of the state,
    held for ``sde_sample_freq`` steps, so a perturbation persists over several steps (a lift)."""
    sde_sample_freq: int = 4
    """Steps between resamplings of the gSDE noise weights (-1: once per rollout)."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layers of the actor and, separately, of the critic."""
    max_episode_steps: int = 50
    """Time limit of training and evaluation episodes (shorter than the registered horizon: more resets, more starts)."""
    translation_cost: float = 0.05
    """Weight of ``-||a[:3]||^2`` (the Franka tasks' end-effector translation) added to the training
    reward: a push the table blocks then costs something, so the policy does not hold one at the
    action limit, where its noise never tries the opposite way. Without it, PPO on LiftCube held the
    cube it had grasped while pressing down at -0.5 to -1 (2 of 3 seeds, 0% at 1M); with 0.05 those
    seeds lift by 500k steps. 0: the task reward alone."""
    binary_gripper: bool = True
    """Franka tasks: the gripper closes fully for a command above 0 and opens otherwise
    (``EndEffectorControlConfig.binary_gripper``), in every setting alike."""
    latent_box: str = "unit"
    """The box the frozen-decoder spaces (``latent``, ``latent-bc``) act in: ``"unit"``, the decoder's
    ``[-1, 1]^d_z``; ``"pca"``, a :class:`~latent_gym.decoders.LatentBasis` fitted to the annotated
    expert latents of the demonstrations (``train_ppo``'s ``demos``, or labelled with its ``lam``),
    ``[-1, 1]^k`` over their top principal directions scaled by their spread. The annotated latents of
    LiftCube use about 10 of the unit box's 32 directions, and PPO's noise in the other 22 acts where
    the decoder was never fitted."""
    basis_explained_variance: float = 0.95
    """``latent_box="pca"``: keep the fewest principal directions that explain this share of the
    annotated latents' variance (unless ``basis_components``). On LiftCube 0.95 keeps 14 of 32
    directions, and decoding the annotated latents' projections on them misses the expert's actions
    by MSE 0.069 (0.9, 10 directions: 0.112; the decoder on the latents themselves: 0.041)."""
    basis_components: int = 0
    """``latent_box="pca"``: keep this many principal directions (0: by ``basis_explained_variance``)."""
    basis_stds: float = 2.0
    """``latent_box="pca"``: standard deviations of the annotated latents along a direction that a unit
    action spans (PPO's initial std 0.37 is then 0.74 of the data's std along every kept direction)."""
    hold_steps: int = 1
    """Env steps every action is held for, the rewards summed (:class:`~latent_gym.wrappers.HoldAction`);
    the agent decides every ``hold_steps`` env steps. Budgets and evaluation points stay in env steps.
    ``gamma`` and ``gae_lambda`` then discount per decision, and a rollout of ``n_steps`` decisions is
    ``n_steps * hold_steps`` env steps: scale them for the same horizon and update rate."""

    def __post_init__(self) -> None:
        for name in ("num_envs", "n_steps", "batch_size", "n_epochs", "max_episode_steps"):
            check_int(name, getattr(self, name))
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "translation_cost"):
            check_number(name, getattr(self, name), 0.0)
        if not 0 < self.gamma <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"gamma and gae_lambda must lie in (0, 1], got {self.gamma!r} and {self.gae_lambda!r}")
        if not (is_int(self.sde_sample_freq) and self.sde_sample_freq == -1):  # -1: once per rollout
            check_int("sde_sample_freq", self.sde_sample_freq)
        if self.target_kl is not None:
            check_number("target_kl", self.target_kl, 0.0)
        if not np.isfinite(self.log_std_init):
            raise ValueError(f"log_std_init must be finite, got {self.log_std_init!r}")
        if not self.net_arch or not all(is_int(width, 1) for width in self.net_arch):
            raise ValueError(f"net_arch must be positive layer widths, got {self.net_arch!r}")
        check_choice("latent_box", self.latent_box, LATENT_BOXES)
        if not is_number(self.basis_explained_variance, 0.0) or not 0 < self.basis_explained_variance <= 1:
            raise ValueError(f"basis_explained_variance must lie in (0, 1], got {self.basis_explained_variance!r}")
        check_int("basis_components", self.basis_components, 0)
        if not is_number(self.basis_stds, 0.0) or self.basis_stds <= 0:
            raise ValueError(f"basis_stds must be a positive finite number, got {self.basis_stds!r}")
        check_int("hold_steps", self.hold_steps)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PPOConfig:
        """The config of ``dataclasses.asdict(config)`` read back from JSON (a stage's config)."""
        return config_from_dict(cls, {**data, "net_arch": tuple(data.get("net_arch", cls.net_arch))}, "PPO config")

    def env_kwargs(self) -> dict[str, Any]:
        """``gym.make`` kwargs of the training and evaluation envs.

        Episodes do not end on success: the tasks' rewards are positive per step (1 while the task
        is solved), and an episode cut short by success would earn less than one that hovers just
        short of it. An evaluation episode counts as solved if it is solved at any step.
        """
        kwargs: dict[str, Any] = {"obs_type": "state", "max_episode_steps": self.max_episode_steps, "terminate_on_success": False}
        if self.binary_gripper:
            from latent_gym.envs.franka.controller import EndEffectorControlConfig

            kwargs["control"] = EndEffectorControlConfig(binary_gripper=True)
        return kwargs


OPTIONAL_FIELDS = {"latent_box": "unit", "basis_explained_variance": 0.95, "basis_components": 0, "basis_stds": 2.0,
                   "hold_steps": 1}  # fmt: skip
"""``PPOConfig`` fields that :func:`config_settings` leaves out at these values (the behaviour from
before they existed), so a run that does not use them keeps the settings and stage key it had."""
FIELDS_ADDED = {"target_kl": None, "use_sde": False, "sde_sample_freq": 4, "translation_cost": 0.0, **OPTIONAL_FIELDS}
"""``PPOConfig`` fields added after runs were saved, each with the value that reproduces such a run."""


def config_settings(config: PPOConfig) -> dict[str, Any]:
    """``dataclasses.asdict(config)`` without the :data:`OPTIONAL_FIELDS` at their old values: what a
    record or a stage key holds (``PPOConfig.from_dict`` reads it back, the defaults filling in)."""
    settings = dataclasses.asdict(config)
    return {key: value for key, value in settings.items() if key not in OPTIONAL_FIELDS or value != OPTIONAL_FIELDS[key]}


def fill_fields_added(saved: dict, added: dict | None = None) -> dict:
    """A saved config dict (JSON form) with the fields added since filled in as the run behaved
    (``added``, default ``PPOConfig``'s ``FIELDS_ADDED``): it still matches a config that keeps
    that behaviour, and no longer matches one whose new default changed it."""
    return {**(FIELDS_ADDED if added is None else added), **saved}


def check_space(space: str) -> None:
    if space not in SPACES:
        raise ValueError(f"space must be one of {SPACES}, got {space!r}")


def make_training_env(task_id: str, config: PPOConfig, seed: int, decoder=None, basis=None):
    """``VecNormalize(DummyVecEnv)`` of ``config.num_envs`` state-observation ``task_id`` envs, seeded.

    With ``decoder`` the agent acts in its latent box (:class:`~latent_gym.rl.vec_env.LatentActionVecEnv`),
    through ``basis`` (a :class:`~latent_gym.decoders.LatentBasis`, needed with ``config.latent_box="pca"``).
    With ``config.hold_steps`` > 1 each sub-env holds the decoded (or physical) action that many steps.
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import latent_gym  # noqa: F401  (registers the ids)
    from latent_gym.rl.vec_env import LatentActionVecEnv
    from latent_gym.wrappers.hold_action import HoldAction

    kwargs = config.env_kwargs()
    basis = _check_basis(config, decoder, basis)

    def make_env():
        env = gym.make(task_id, **kwargs)
        if config.translation_cost:
            env = TranslationCost(env, config.translation_cost)
        if config.hold_steps > 1:
            # Under the batched decoding: its decoder reads no frames, so holding the physical action holds the latent.
            env = HoldAction(env, config.hold_steps)
        return Monitor(env, info_keywords=("is_success",))

    venv = DummyVecEnv([make_env] * config.num_envs)
    venv.seed(seed)
    if decoder is not None:
        venv = LatentActionVecEnv(venv, decoder, basis)
    return VecNormalize(venv, gamma=config.gamma)


def _check_basis(config: PPOConfig, decoder, basis):
    """The basis a latent env acts through: given with ``latent_box="pca"``, absent otherwise."""
    if decoder is None or config.latent_box == "unit":
        if basis is not None:
            raise ValueError(f"a basis is for latent spaces with latent_box='pca', got latent_box={config.latent_box!r}")
        return None
    if basis is None:
        raise ValueError(
            "latent_box='pca' needs the LatentBasis of the annotated latents: fit_latent_basis(decoder.unit_from_latent(latents)) "
            "(train_ppo fits it from its demonstrations)"
        )
    return basis


def fit_basis(config: PPOConfig, units: np.ndarray):
    """The :class:`~latent_gym.decoders.LatentBasis` of unit-box latents ``units`` with ``config``'s ``basis_*`` settings."""
    from latent_gym.decoders.basis import fit_latent_basis

    return fit_latent_basis(units, config.basis_explained_variance, config.basis_components or None, config.basis_stds)


class TranslationCost(gym.Wrapper):
    """Subtract ``weight * ||action[:3]||^2`` from every reward (training envs only; success is untouched)."""

    def __init__(self, env: gym.Env, weight: float):
        super().__init__(env)
        self.weight = float(weight)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        translation = np.asarray(action, dtype=np.float64)[:3]
        return observation, float(reward) - self.weight * float(translation @ translation), terminated, truncated, info


def make_ppo(envs, config: PPOConfig, seed: int, verbose: int = 0, online_decoder=None):
    """An SB3 PPO agent with ``config``'s hyper-parameters on ``envs`` (CPU).

    With ``online_decoder`` the actor's head ends in a trainable copy of it
    (:class:`~latent_gym.rl.policies.DecodedActorPolicy`); ``envs`` are then physical ones.
    """
    import torch
    from stable_baselines3 import PPO

    policy_kwargs = {"net_arch": list(config.net_arch), "activation_fn": torch.nn.ReLU, "ortho_init": False,
                     "log_std_init": config.log_std_init}  # fmt: skip
    policy: Any = "MlpPolicy"
    if online_decoder is not None:
        from latent_gym.rl.policies import DecodedActorPolicy

        policy, policy_kwargs["decoder"] = DecodedActorPolicy, online_decoder
    model = PPO(
        policy, envs, n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
        learning_rate=config.learning_rate, gamma=config.gamma, gae_lambda=config.gae_lambda, clip_range=config.clip_range,
        ent_coef=config.ent_coef, target_kl=config.target_kl, use_sde=config.use_sde, sde_sample_freq=config.sde_sample_freq,
        policy_kwargs=policy_kwargs, seed=seed, device="cpu", verbose=verbose,
    )  # fmt: skip
    model.set_logger(sb3_logger(verbose))
    return model


def sb3_logger(verbose: int = 0, tracker=None):
    """A stable-baselines3 logger that writes no files of its own (stdout with ``verbose``; SB3's
    values to ``tracker``, a :mod:`latent_gym.tracking` tracker, as ``sb3/<key>``), for
    ``model.set_logger``.

    Without one, every ``learn()`` makes an empty ``SB3-<date>`` folder in the system temp directory
    (SB3's default log folder); a run writes only under its own folder.
    """
    import sys

    from stable_baselines3.common.logger import HumanOutputFormat, KVWriter, Logger

    class ToTracker(KVWriter):
        def write(self, key_values, key_excluded, step: int = 0) -> None:
            tracker.log({"split": "sb3", "step": step, **key_values})

    formats = [HumanOutputFormat(sys.stdout)] if verbose else []
    return Logger(folder=None, output_formats=formats + ([ToTracker()] if tracker is not None else []))


class NormalizedAgent:
    """An SB3 model behind its ``VecNormalize`` observation statistics: the evaluator's ``predict``."""

    def __init__(self, model, vec_normalize):
        self.model, self.vec_normalize = model, vec_normalize

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.model.predict(self.vec_normalize.normalize_obs(observation), state, episode_start, deterministic)


def _eval_envs(task_id: str, config: PPOConfig, decoder, basis=None):
    from latent_gym.evaluation import make_eval_envs
    from latent_gym.wrappers import HoldAction, LatentActionSpace

    wrappers = [] if decoder is None else [lambda env: LatentActionSpace(env, decoder, basis=basis)]
    if config.hold_steps > 1:
        wrappers.append(lambda env: HoldAction(env, config.hold_steps))
    return make_eval_envs(task_id, config.num_envs, "sync", config.env_kwargs(), wrappers)


@dataclass
class LearningCurve:
    """Deterministic success on fixed seeds at regular env-step counts during one training run."""

    steps: list[int]
    """Env steps (all sub-envs together) trained before each evaluation."""
    successes: list[int]
    """Successful evaluation episodes at each point."""
    episodes: int
    """Evaluation episodes per point (the seeds ``latent_gym.evaluation.eval_seeds(episodes)``)."""
    train_seconds: float = 0.0
    """Wall-clock seconds spent collecting and learning (evaluations excluded)."""
    eval_seconds: float = 0.0
    """Wall-clock seconds spent evaluating."""

    @property
    def rates(self) -> list[float]:
        return [s / self.episodes for s in self.successes]

    def as_dict(self) -> dict[str, Any]:
        return {"steps": self.steps, "successes": self.successes, "episodes": self.episodes,
                "train_seconds": self.train_seconds, "eval_seconds": self.eval_seconds}  # fmt: skip


def train_ppo(
    task_id: str,
    space: str,
    total_timesteps: int,
    seed: int = 0,
    config: PPOConfig | None = None,
    lam=None,
    decoder=None,
    bc=None,
    eval_every: int = 25_000,
    eval_episodes: int = 30,
    log=print,
    checkpoint_dir=None,
    demos: tuple[np.ndarray, np.ndarray, float] | None = None,
    tracking: str = "none",
    tracking_dir=None,
    basis=None,
) -> tuple[Any, Any, LearningCurve, dict[str, Any]]:
    """Train PPO in ``space`` and evaluate it every ``eval_every`` env steps (and before training).

    ``decoder`` (a loaded model) is needed by the latent spaces; ``bc`` (a
    :class:`~latent_gym.rl.bc.BCConfig`, default ``BCConfig()``) by the ``latent-bc`` ones, with
    ``demos`` (what :func:`~latent_gym.rl.bc.collect_latent_demos` returns for ``bc``) or ``lam``
    (a loaded LAM) to label them here. With ``config.latent_box="pca"`` the latent agent acts
    through ``basis`` (a :class:`~latent_gym.decoders.LatentBasis`), by default one fitted
    (:func:`fit_basis`) to the demonstrations' annotated latents (``demos`` or labelled with
    ``lam``), and the cloning regresses on the demonstrations' actions in its box.
    Returns the model, its VecNormalize, the learning curve and what the behaviour cloning
    measured (empty for the other spaces). Evaluations run in ``config.num_envs`` sync sub-envs
    (autoreset off, each seed exactly once) and are not counted in ``curve.train_seconds``.
    ``total_timesteps``, ``eval_every`` and the curve's steps count env steps, also when
    ``config.hold_steps`` makes one agent decision several of them.

    With ``checkpoint_dir`` the agent, its VecNormalize statistics and the curve so far are saved
    there after every evaluation, and a run started again with the same arguments continues from
    the last one (the remaining steps, not bit-identical: SB3 saves no RNG or rollout state).
    A run with ``bc.regularization_steps`` also keeps its demonstrations there (``demos.npz``), a
    run in a basis its basis (``latent_basis/``, for acting with the agent later).
    ``tracking`` (``tensorboard``, ``wandb``) logs the evaluation success (``eval/success``) and
    SB3's values (``sb3/...``) at their env steps into ``tracking_dir`` (default: ``checkpoint_dir``).
    """
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    from latent_gym.evaluation import eval_seeds, run_episodes
    from latent_gym.stops import StopRequests

    check_space(space)
    config = config or PPOConfig()
    check_int("total_timesteps", total_timesteps)
    check_int("eval_every", eval_every)
    if space != "physical" and decoder is None:
        raise ValueError(f"space={space!r} needs a decoder (decoder=...)")
    if space.startswith("latent-bc") and demos is None and lam is None:
        raise ValueError(f"space={space!r} clones labelled demonstrations: pass demos=... or a LAM to label them (lam=...)")
    if space.startswith("latent-bc") and bc is None:
        from latent_gym.rl.bc import BCConfig

        bc = BCConfig()
    frozen = space in FROZEN_DECODER_SPACES
    if frozen and config.latent_box == "pca" and basis is None:
        if demos is None and lam is None:
            raise ValueError("latent_box='pca' fits its basis to annotated latents: pass demos=..., lam=... or basis=...")
        from latent_gym.rl.bc import BCConfig

        demos = (
            demos
            or _load_demos(checkpoint_dir)
            or _collect_demos(task_id, lam, decoder, bc or BCConfig(), config, checkpoint_dir)
        )
        basis = fit_basis(config, demos[1])
    elif not frozen and config.latent_box != "unit":
        raise ValueError(
            f"latent_box={config.latent_box!r} is for the frozen-decoder spaces {FROZEN_DECODER_SPACES}, not {space!r}"
        )
    if basis is not None and checkpoint_dir is not None:
        from pathlib import Path

        basis.save(Path(checkpoint_dir) / _BASIS)

    def in_box(labelled: tuple[np.ndarray, np.ndarray, float]) -> tuple[np.ndarray, np.ndarray, float]:
        """Demonstrations whose unit-box latents are the agent's actions in its box."""
        states, units, expert_success = labelled
        return states, units if basis is None else basis.action_from_unit(units), expert_success

    envs = make_training_env(task_id, config, seed, decoder if frozen else None, basis)
    identity = {"task_id": task_id, "space": space, "total_timesteps": total_timesteps, "seed": seed,
                "config": dataclasses.asdict(config), "bc": None if bc is None else dataclasses.asdict(bc),
                "eval_every": eval_every, "eval_episodes": eval_episodes}  # fmt: skip
    resumed = _load_progress(checkpoint_dir, identity, envs, log)
    cloning = space.startswith("latent-bc")
    if resumed is not None:
        model, envs, curve, bc_info, env_steps = resumed
    else:
        model = make_ppo(envs, config, seed, online_decoder=decoder if space == "latent-bc-online" else None)
        curve, bc_info, env_steps = LearningCurve([], [], eval_episodes), {}, 0
        if cloning:
            from latent_gym.rl.bc import pretrain_actor

            started = time.perf_counter()
            demos = demos or _collect_demos(task_id, lam, decoder, bc, config, checkpoint_dir)
            states, targets, expert_success = in_box(demos)
            mse = pretrain_actor(model, envs, states, targets, bc)
            bc_info = {"pairs": len(states), "expert_success": expert_success, "train_mse": mse,
                       "seconds": time.perf_counter() - started}  # fmt: skip
            log(f"  behaviour cloning: {len(states)} labelled states (expert success {expert_success:.0%}), MSE {mse:.4f}")
    tracker = None
    if tracking != "none":
        from latent_gym.tracking import open_tracker

        folder = tracking_dir or checkpoint_dir
        if folder is None:
            raise ValueError(f"tracking={tracking!r} needs a folder to write into: pass tracking_dir or checkpoint_dir")
        tracker = open_tracker(tracking, folder, config={"identity": identity})
        model.set_logger(sb3_logger(0, tracker))
    seeds = eval_seeds(eval_episodes)
    eval_envs = _eval_envs(task_id, config, decoder if frozen else None, basis)
    agent = NormalizedAgent(model, envs)
    # This session's training time = its wall time minus its evaluations, added to what was saved.
    session_started, train_before, eval_before = time.perf_counter(), curve.train_seconds, curve.eval_seconds

    def save_progress() -> None:
        curve.train_seconds = train_before + time.perf_counter() - session_started - (curve.eval_seconds - eval_before)
        if checkpoint_dir is not None:
            _save_progress(checkpoint_dir, identity, model, envs, curve, bc_info, env_steps)

    def evaluate(steps: int) -> None:
        started = time.perf_counter()
        episodes, _ = run_episodes(agent, eval_envs, seeds)
        curve.steps.append(int(steps))
        curve.successes.append(sum(e.success for e in episodes))
        curve.eval_seconds += time.perf_counter() - started
        log(f"  {steps:>9,} steps: eval success {curve.successes[-1]}/{eval_episodes}")
        if tracker is not None:
            tracker.log({"split": "eval", "step": int(steps), "success": curve.successes[-1] / eval_episodes})
        save_progress()

    warmup = bc.critic_warmup if cloning else 0
    regression = None
    if cloning and bc.regularization_steps:
        from latent_gym.rl.bc import CloneRegression, regularization_rate

        # A resumed run reads the demonstrations it saved (labels them again if it saved none).
        demos = demos or _load_demos(checkpoint_dir) or _collect_demos(task_id, lam, decoder, bc, config, checkpoint_dir)
        states, targets, _ = in_box(demos)
        regression = CloneRegression(model.policy, envs, states, targets, bc)

    class EvaluateEvery(BaseCallback):
        """Counts env steps (SB3's ``num_timesteps`` counts decisions: fewer with ``hold_steps``), evaluates, stops."""

        regularized_at = env_steps
        budget_spent = False

        def _on_rollout_start(self) -> None:  # SB3 calls it after every update (and before the first rollout)
            if regression is not None and env_steps > max(warmup, self.regularized_at):
                rate = regularization_rate(bc, env_steps)
                if rate > 0:
                    regression.fit(bc.regularization_steps, rate)
                self.regularized_at = env_steps
            # SB3 stops on its own count, never before ours: the rollout that crosses the budget was the last.
            self.budget_spent = env_steps >= total_timesteps

        def _on_rollout_end(self) -> None:  # SB3 calls it between collecting a rollout and training on it
            if warmup:
                from latent_gym.rl.bc import actor_parameters

                # Rollouts within the warm-up give the actor no gradient, and Adam skips it.
                for parameter in actor_parameters(self.model.policy):
                    parameter.requires_grad_(env_steps > warmup)

        def _on_step(self) -> bool:
            nonlocal env_steps
            env_steps += sum(int(info.get("held_steps", 1)) for info in self.locals["infos"])
            point = len(curve.steps) * eval_every
            if env_steps >= point and point <= total_timesteps:  # past the budget, the last rollout ends in one evaluation
                evaluate(env_steps)
            return stops.signal_name is None and not self.budget_spent  # False ends learn() after this env step

    try:
        with StopRequests() as stops:
            if not curve.steps:
                evaluate(0)
            # Every decision takes at least one env step: SB3's budget in decisions is never the first to run out.
            remaining = total_timesteps - env_steps
            if remaining > 0:
                model.learn(total_timesteps=remaining, callback=EvaluateEvery(), reset_num_timesteps=resumed is None)
            if stops.signal_name is not None:
                save_progress()
                raise stops.stop(f"PPO ({space}) at {env_steps:,} of {total_timesteps:,} steps")
        if curve.steps[-1] < total_timesteps:  # SB3 finishes its last rollout: evaluate once at the end
            evaluate(env_steps)
    finally:
        eval_envs.close()
        if tracker is not None:
            tracker.close()
    return model, envs, curve, bc_info


_BASIS = "latent_basis"
_PROGRESS = "progress.json"


def _save_progress(folder, identity: dict, model, envs, curve: LearningCurve, bc_info: dict, env_steps: int) -> None:
    """The agent, its VecNormalize, the curve and the env steps so far, written together (progress.json last)."""
    import json
    from pathlib import Path

    from latent_gym.atomic_files import write_files_together

    def save_model(path: Path) -> None:
        with open(path, "wb") as handle:  # a handle: SB3 would add ".zip" to a temporary name
            model.save(handle)

    folder = Path(folder)
    progress = {"identity": identity, "num_timesteps": int(model.num_timesteps), "env_steps": int(env_steps),
                "curve": curve.as_dict(), "bc": bc_info}  # fmt: skip
    write_files_together({
        folder / "model.zip": save_model,
        folder / "vecnormalize.pkl": lambda path: envs.save(str(path)),
        folder / _PROGRESS: lambda path: path.write_text(json.dumps(progress, indent=1)),
    })  # fmt: skip


_DEMOS = "demos.npz"


def _collect_demos(task_id: str, lam, decoder, bc, config: PPOConfig, folder) -> tuple[np.ndarray, np.ndarray, float]:
    """The cloning's labelled states (:func:`~latent_gym.rl.bc.collect_latent_demos`), kept in
    ``folder`` when the run regularizes towards them, so that a resumed run has them again."""
    from latent_gym.rl.bc import collect_latent_demos

    states, targets, expert_success = collect_latent_demos(task_id, lam, decoder, bc, config.max_episode_steps)
    if folder is not None and bc.regularization_steps:
        from pathlib import Path

        from latent_gym.atomic_files import write_files_together

        def save(path) -> None:
            with open(path, "wb") as handle:  # a handle: numpy would add ".npz" to a temporary name
                np.savez(handle, states=states, targets=targets, expert_success=expert_success)

        write_files_together({Path(folder) / _DEMOS: save})
    return states, targets, expert_success


def _load_demos(folder):
    """The demonstrations a run saved beside its checkpoint, else None."""
    from pathlib import Path

    if folder is None or not (path := Path(folder) / _DEMOS).is_file():
        return None
    with np.load(path) as saved:
        return saved["states"], saved["targets"], float(saved["expert_success"])


def _load_progress(folder, identity: dict, envs, log):
    """(model, envs, curve, bc_info, env steps) saved in ``folder`` by a run with ``identity``, else None."""
    import json
    from pathlib import Path

    if folder is None or not (Path(folder) / _PROGRESS).is_file():
        return None
    folder = Path(folder)
    progress = json.loads((folder / _PROGRESS).read_text())
    saved = progress.get("identity") or {}
    if isinstance(saved.get("config"), dict):
        saved = {**saved, "config": fill_fields_added(saved["config"])}
    if isinstance(saved.get("bc"), dict):
        from latent_gym.rl.bc import FIELDS_ADDED as BC_FIELDS_ADDED

        saved = {**saved, "bc": fill_fields_added(saved["bc"], BC_FIELDS_ADDED)}
    if saved != json.loads(json.dumps(identity)):
        log(f"  {folder} holds a run with other settings: starting afresh")
        return None
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    envs = VecNormalize.load(str(folder / "vecnormalize.pkl"), envs.venv)
    model = PPO.load(folder / "model.zip", env=envs, device="cpu")
    model.set_logger(sb3_logger())  # SB3 saves no logger
    curve = LearningCurve(**progress["curve"])
    env_steps = int(progress.get("env_steps", model.num_timesteps))  # saved before hold_steps existed: one per decision
    log(f"  resumed from {folder} at {env_steps:,} steps")
    return model, envs, curve, progress["bc"], env_steps
