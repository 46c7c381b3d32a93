"""The whole pipeline as one library call: collect -> train a LAM -> fit a decoder -> score.

:func:`run_pipeline` runs the ``latent-gym`` commands' own ``run`` functions with typed configs
(no argv), so each stage prints and writes what the command does. ``latent-gym demo`` is this
pipeline on its default config plus a summary; the RL examples build their tiny LAM and
decoder with it. Every stage resumes: rerunning with the same config keeps the recorded
episodes and the training steps already done.

Under ``out``: ``data/`` (the recording), ``lam/`` (the LAM checkpoint and its training curve),
``decoder/`` (the latent-to-action decoder) and, when scoring, ``proxy_metrics.json`` and
``env_loop_metrics.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class PipelineConfig:
    """What the pipeline builds; the defaults are the demo's embedded default (a few CPU minutes)."""

    env: str = "latent_gym/FrankaLiftCube-v0"
    """Task whose expert episodes are recorded and in whose loop the LAM is scored."""
    episodes: int = 24
    """Noisy-expert episodes to record (10% are held out for validation and scoring)."""
    noise: float = 0.1
    """Std of the Gaussian noise on the expert's normalized actions (diverse data)."""
    expert_style: str = "fast"
    """Pace of the scripted expert. ``fast`` keeps the pipeline a few CPU minutes long (human-paced
    episodes are ~8x longer and fail under this much noise); ``latent-gym collect`` defaults to ``human``."""
    image_size: int = 64
    """Frame side in pixels for recording, training and scoring."""
    steps: int = 400
    """LAM training steps (AdamW, batch ``batch_size``)."""
    batch_size: int = 32
    """LAM training batch size."""
    latent_dim: int = 32
    """d_z of the LAM (the paper's default)."""
    regularizer: str = "vae"
    """LAM regularizer (the paper recommends VAE with lambda 1e-7)."""
    width: int | None = None
    """Base channel count of the LAM's conv backbone (None: the backbone's default)."""
    decoder_steps: int = 1000
    """Optimizer steps of the latent-to-action decoder (an MLP)."""
    decoder_hidden_sizes: tuple[int, ...] = (256, 256)
    """Widths of the decoder MLP's hidden layers."""
    score: bool = True
    """Score the LAM: proxy metrics on the held-out episodes and ``score_episodes`` in the env loop."""
    score_episodes: int = 4
    """Episodes of the env loop scored with ScoreLatentActions (seeds after the recorded ones)."""
    seed: int = 0
    """Seed of collection, training and scoring."""
    progress: bool = True
    """Show progress bars."""

    def __post_init__(self) -> None:
        for name in ("episodes", "image_size", "steps", "batch_size", "latent_dim", "decoder_steps", "score_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.episodes < 2:
            raise ValueError(f"episodes must be at least 2 (one is held out), got {self.episodes!r}")
        if not (isinstance(self.noise, (int, float)) and math.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"noise must be a finite number >= 0, got {self.noise!r}")
        from latent_gym.envs import EXPERT_STYLES

        if self.expert_style not in EXPERT_STYLES:
            raise ValueError(f"expert_style must be one of {EXPERT_STYLES}, got {self.expert_style!r}")
        self.lam_config()  # regularizer, width and image size checked before anything runs

    def lam_config(self):
        """The LAM this pipeline trains: LAPO with the configured regularizer and size."""
        from latent_gym.lam import LAMConfig

        return LAMConfig(
            paradigm="lapo",
            regularizer=self.regularizer,
            latent_dim=self.latent_dim,
            image_size=self.image_size,
            width=self.width,
            seed=self.seed,
        )


@dataclass(frozen=True)
class PipelineResult:
    """Where the pipeline's outputs are, and its scores."""

    data: Path
    """The recording."""
    lam: Path
    """The LAM checkpoint directory."""
    decoder: Path
    """The decoder checkpoint directory."""
    proxy_metrics: dict | None
    """``proxy_metrics.json``: the score settings and, by checkpoint, the LAM's metrics on the held-out episodes (None unscored)."""
    env_loop: list[dict] | None
    """One ``info["lam_metrics"]`` per scored env-loop episode, then ``{"probes": ...}``."""


def run_pipeline(config: PipelineConfig, out: str | Path) -> PipelineResult:
    """Run every stage into ``out``; a failure in the first stage leaves no new ``out`` behind."""
    import gymnasium as gym

    from latent_gym.commands import collect, fit_decoder, score, train_lam
    from latent_gym.data import CollectConfig
    from latent_gym.decoders import FitConfig
    from latent_gym.training import TrainConfig

    gym.spec(config.env)  # an unknown id or an env module that does not import fails before anything is written
    out = Path(out)
    existed = out.exists()
    data, lam_dir, decoder = out / "data", out / "lam", out / "decoder"
    try:
        _stage("collect", collect.run, CollectConfig(
            env_id=config.env, out=str(data), episodes=config.episodes, policy="expert", noise=config.noise,
            expert_style=config.expert_style, seed=config.seed, image_size=config.image_size, resume=True, show_progress=config.progress,
        ))  # fmt: skip
    except BaseException:
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # collect left nothing behind; neither does the pipeline
        raise
    _stage("train-lam", train_lam.run, train_lam.Config(
        train=TrainConfig(data=str(data), out=str(lam_dir), steps=config.steps, batch_size=config.batch_size,
                          seed=config.seed, val_every=0, resume=(lam_dir / "config.json").exists(),
                          progress=config.progress),
        lam=config.lam_config(),
    ))  # fmt: skip
    _stage("fit-decoder", fit_decoder.run, fit_decoder.Config(
        lam=str(lam_dir), data=str(data), out=str(decoder), hidden_sizes=config.decoder_hidden_sizes,
        fit=FitConfig(steps=config.decoder_steps, seed=config.seed), env=config.env, progress=config.progress,
    ))  # fmt: skip
    if not config.score:
        return PipelineResult(data, lam_dir, decoder, None, None)
    metrics_path = out / "proxy_metrics.json"
    _stage(
        "score",
        score.run,
        score.Config(lam=(str(lam_dir),), data=str(data), json=str(metrics_path), force=True, progress=config.progress),
    )
    from latent_gym.lam import load

    print(f"\nscoring {config.score_episodes} expert episodes of {config.env} inside the env loop", flush=True)
    loop = score_in_env_loop(config, load(lam_dir))
    (out / "env_loop_metrics.json").write_text(json.dumps(loop, indent=2))
    return PipelineResult(data, lam_dir, decoder, json.loads(metrics_path.read_text()), loop)


def _stage(command: str, run, config) -> None:
    """``latent-gym <command>``'s run on ``config``; a non-zero status ends the pipeline with it
    (a stop signal raises :class:`~latent_gym.stops.Stopped` through it, so no later stage starts)."""
    print(f"\n== latent-gym {command} ==", flush=True)
    status = run(config)
    if status:
        raise SystemExit(status)


def score_in_env_loop(config: PipelineConfig, lam) -> list[dict]:
    """Run the noisy expert with ScoreLatentActions; one ``info["lam_metrics"]`` per episode."""
    import gymnasium as gym

    from latent_gym.envs import make_expert
    from latent_gym.wrappers import ScoreLatentActions

    env = ScoreLatentActions(gym.make(config.env, image_size=config.image_size), lam)
    summaries = []
    try:
        for episode in range(config.score_episodes):
            obs, _ = env.reset(seed=config.seed + config.episodes + episode)
            expert = make_expert(env, noise=config.noise, style=config.expert_style)
            expert.reset()
            while True:
                obs, _, terminated, truncated, info = env.step(expert(obs))
                if terminated or truncated:
                    summaries.append({**info["lam_metrics"], "is_success": bool(info["is_success"])})
                    break
        # The probes hold out whole episodes, so they need two at least.
        summaries.append({"probes": env.fit_probes() if config.score_episodes >= 2 else None})
    finally:
        env.close()
    return summaries
