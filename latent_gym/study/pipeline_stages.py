"""Stage kinds of the demo's pipeline and the RL benchmark, beside the study's (``collect``,
``lam``, ``score`` serve them too): thin library calls with paths from the cache, like
:mod:`latent_gym.study.stages`.

- ``decoder``: a latent-to-action decoder fitted on a recording's IDM latents
  (:func:`latent_gym.decoders.fit_decoder_on_dataset`); output: the decoder checkpoint;
- ``loop_score``: the LAM scored inside an env loop of the noisy expert (:func:`score_in_env_loop`);
  output: ``env_loop_metrics.json``;
- ``bc_demos``: expert states labelled with the LAM's IDM latents, the behaviour cloning's data
  (:func:`latent_gym.rl.bc.collect_latent_demos`); output: ``demos.npz``;
- ``ppo``: one PPO run in the physical or a latent space (:func:`latent_gym.rl.ppo.train_ppo`),
  from a behaviour-cloned start for the ``latent-bc`` spaces; resumes from the agent it saves
  after every evaluation; result: the learning curve;
- ``rl_throughput``: env steps/s of PPO's training vector env under random actions
  (:func:`latent_gym.rl.throughput.training_env_throughput`).

A LAM or decoder is an input stage's output, or a checkpoint given by path: the stage's config
then holds :func:`given_checkpoint` (its path and weights' sha256) under ``given``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from latent_gym.study.cache import StageContext

LOOP_FILE = "env_loop_metrics.json"
DEMOS_FILE = "demos.npz"


def given_checkpoint(path: str | Path) -> dict:
    """What a stage's config holds for a checkpoint given by path: a retrained one changes the key."""
    from latent_gym.checkpoints import WEIGHTS_FILE, file_sha256

    path = Path(path).resolve()
    return {"path": str(path), "weights_sha256": file_sha256(path / WEIGHTS_FILE)}


def checkpoint_dir(context: StageContext, role: str) -> Path:
    """The folder of the ``role`` checkpoint: its input stage's output, or the given path."""
    if role in context.inputs:
        return context.inputs[role]
    return Path(context.stage.config["given"][role]["path"])


def _use_threads(context: StageContext) -> None:
    if context.threads:
        import torch

        torch.set_num_threads(context.threads)


# ------------------------------------------------------------------------------ decoder
def run_decoder(context: StageContext) -> dict:
    """Fit the decoder on the ``data`` recording encoded by the ``lam``; result: its errors."""
    from latent_gym.decoders import FitConfig, fit_decoder_on_dataset, save_decoder
    from latent_gym.envs.registration import env_action_shape

    config = context.stage.config
    _use_threads(context)
    decoder, report = fit_decoder_on_dataset(
        str(checkpoint_dir(context, "lam")),
        str(context.inputs["data"]),
        kind=config["kind"],
        hidden_sizes=tuple(config["hidden_sizes"]),
        fit=FitConfig(**config["fit"]),
        progress=False,
        env_action_shape=env_action_shape(config["env_id"]),
    )
    with context.staging() as folder:
        save_decoder(decoder, folder, report)
    return decoder_errors(report)


def decoder_errors(report: dict) -> dict:
    """The physical-action errors of a decoder's fit report (``fit-decoder``'s): held out, per
    action dimension, the mean-action baseline's, and on the training pairs."""
    val = report.get("val") or {}
    return {
        "val_mse": val.get("mse"),
        "val_mse_per_dim": val.get("mse_per_dim"),
        "val_mean_action_mse": report.get("val_mean_action_mse"),
        "train_mse": (report.get("train") or {}).get("mse"),
    }


# ------------------------------------------------------------------------------ loop_score
def score_in_env_loop(
    lam, env_id: str, image_size: int, episodes: int, first_seed: int, noise: float, expert_style: str
) -> list[dict]:
    """Run the noisy expert with ScoreLatentActions for ``episodes`` episodes (seeds from
    ``first_seed``): one ``info["lam_metrics"]`` per episode, then ``{"probes": ...}``."""
    import gymnasium as gym

    from latent_gym.envs import make_expert
    from latent_gym.wrappers import ScoreLatentActions

    env = ScoreLatentActions(gym.make(env_id, image_size=image_size), lam)
    summaries = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=first_seed + episode)
            expert = make_expert(env, noise=noise, style=expert_style)
            expert.reset()
            while True:
                obs, _, terminated, truncated, info = env.step(expert(obs))
                if terminated or truncated:
                    summaries.append({**info["lam_metrics"], "is_success": bool(info["is_success"])})
                    break
        # The probes hold out whole episodes, so they need two at least.
        summaries.append({"probes": env.fit_probes() if episodes >= 2 else None})
    finally:
        env.close()
    return summaries


def run_loop_score(context: StageContext) -> dict:
    from latent_gym.lam import load

    _use_threads(context)
    loop = score_in_env_loop(load(checkpoint_dir(context, "lam")), **context.stage.config)
    with context.staging() as folder:
        (folder / LOOP_FILE).write_text(json.dumps(loop, indent=2))
    episodes = [entry for entry in loop if "probes" not in entry]
    return {"episodes": len(episodes), "successes": sum(entry["is_success"] for entry in episodes)}


# ------------------------------------------------------------------------------ bc_demos
def run_bc_demos(context: StageContext) -> dict:
    """Label the scripted expert's states with the LAM's IDM latents (as unit-box actions of the decoder)."""
    from latent_gym.decoders import load_decoder
    from latent_gym.lam import load
    from latent_gym.rl.bc import BCConfig, collect_latent_demos

    config = context.stage.config
    _use_threads(context)
    lam, decoder = load(checkpoint_dir(context, "lam")), load_decoder(checkpoint_dir(context, "decoder"))
    states, targets, expert_success = collect_latent_demos(
        config["task_id"], lam, decoder, BCConfig(**config["demos"]), config["max_episode_steps"]
    )
    with context.staging() as folder:
        np.savez(folder / DEMOS_FILE, states=states, targets=targets, expert_success=expert_success)
    return {"pairs": len(states), "expert_success": expert_success}


def read_demos(folder: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """(states, unit latents, expert success) of a ``bc_demos`` stage's output."""
    with np.load(Path(folder) / DEMOS_FILE) as saved:
        return saved["states"], saved["targets"], float(saved["expert_success"])


# ------------------------------------------------------------------------------ ppo
def run_ppo(context: StageContext) -> dict:
    """One PPO run; its agent, VecNormalize and curve are saved in ``output/`` after every
    evaluation, so an interrupted attempt continues from the last one."""
    from latent_gym.decoders import load_decoder
    from latent_gym.rl.bc import BCConfig
    from latent_gym.rl.ppo import PPOConfig, train_ppo

    config = context.stage.config
    _use_threads(context)
    decoder = None if config["space"] == "physical" else load_decoder(checkpoint_dir(context, "decoder"))
    demos = read_demos(context.inputs["demos"]) if "demos" in context.inputs else None
    bc = None if config["bc"] is None else BCConfig(**config["bc"])
    model, _, curve, bc_info = train_ppo(
        config["task_id"],
        config["space"],
        config["total_timesteps"],
        config["seed"],
        PPOConfig.from_dict(config["ppo"]),
        decoder=decoder,
        bc=bc,
        eval_every=config["eval_every"],
        eval_episodes=config["eval_episodes"],
        checkpoint_dir=context.out,
        demos=demos,
        tracking=context.log,
    )
    return {
        "curve": curve.as_dict(),
        "bc": bc_info,
        # env steps (a held latent is several env steps per agent decision, which SB3 counts)
        "train_steps_per_s": curve.steps[-1] / max(curve.train_seconds, 1e-9),
    }


# ------------------------------------------------------------------------------ rl_throughput
def run_rl_throughput(context: StageContext) -> dict:
    """Env steps/s of the training env (timed alone: stages running beside it would slow it)."""
    from latent_gym.decoders import load_decoder
    from latent_gym.rl.ppo import PPOConfig
    from latent_gym.rl.throughput import training_env_throughput

    config = context.stage.config
    _use_threads(context)
    decoded = "decoder" in context.inputs or "decoder" in config.get("given", {})
    decoder = load_decoder(checkpoint_dir(context, "decoder")) if decoded else None
    return training_env_throughput(config["task_id"], PPOConfig.from_dict(config["ppo"]), decoder, config["steps"])
