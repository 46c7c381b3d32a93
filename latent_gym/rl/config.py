"""The arguments every latent-space RL example shares, and the latent env they describe."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tyro

from latent_gym.config_checks import check_choice
from latent_gym.pipeline import PipelineConfig, run_pipeline

TINY_PIPELINE = PipelineConfig(
    episodes=8,
    noise=0.2,
    image_size=32,
    steps=200,
    batch_size=16,
    latent_dim=8,
    width=16,
    decoder_steps=500,
    decoder_hidden_sizes=(128, 128),
    score=False,
)
"""The tiny LAM and decoder the examples build when no --lam/--decoder is given (about a minute)."""

FLAGS = {PipelineConfig: {name: tyro.conf.Suppress for name in ("env", "seed", "score", "score_episodes")}}
"""The tiny pipeline runs on the example's own --env-id and --seed, unscored."""


@dataclass
class LatentRLArgs:
    """Arguments every latent-space RL example shares (each script subclasses it)."""

    env_id: str = "latent_gym/FrankaLiftCube-v0"
    """Physical task; the agent acts in latent_gym/Latent-<Task>."""
    lam: str | None = None
    """LAM checkpoint directory; with --lam or --decoder unset, a tiny pipeline is built under --out."""
    decoder: str | None = None
    """Decoder checkpoint directory (latent-gym fit-decoder --out)."""
    obs_type: str = "state"
    """'state' (MlpPolicy) or 'pixels' (MultiInputPolicy with a CNN; needs --image-size >= 36)."""
    image_size: int = 64
    """Camera image side for pixel observations (and frames of an o_t-conditioned decoder)."""
    total_timesteps: int = 20_000
    """Env steps to train for."""
    num_envs: int = 1
    """Parallel envs (DummyVecEnv)."""
    eval_episodes: int = 5
    """Episodes of the final deterministic evaluation."""
    seed: int = 0
    """Seed of the envs, the agent and the tiny pipeline."""
    out: str = "runs/latent_agent"
    """Output folder: training_curve.png, results.json, the agent, and the tiny pipeline (pipeline/)."""
    pipeline: PipelineConfig = field(default_factory=lambda: TINY_PIPELINE)
    """The tiny pipeline built when --lam or --decoder is unset (``--pipeline.episodes 2``, ...)."""
    threads: int = 1
    """torch threads (1 is fastest for small models on a shared CPU)."""

    def __post_init__(self) -> None:
        check_choice("obs_type", self.obs_type, ("state", "pixels"))
        if self.obs_type == "pixels" and self.image_size < 36:
            raise ValueError(f"SB3's CNN needs images of at least 36x36; got image_size={self.image_size!r}")

    @property
    def policy(self) -> str:
        """SB3 policy name for the observation type."""
        return "MlpPolicy" if self.obs_type == "state" else "MultiInputPolicy"


def latent_space_dirs(
    lam: str | None, decoder: str | None, pipeline: PipelineConfig, env_id: str, seed: int, out: str | Path
) -> tuple[Path, Path]:
    """(LAM, decoder) folders: the given ones, or those of ``pipeline`` built (unscored, on
    ``env_id`` and ``seed``) under ``out/pipeline``; a rerun reuses its finished stages."""
    if lam is not None and decoder is not None:
        return Path(lam), Path(decoder)
    built = run_pipeline(dataclasses.replace(pipeline, env=env_id, seed=seed, score=False), Path(out) / "pipeline")
    return built.lam, built.decoder


def latent_env_kwargs(args: LatentRLArgs) -> tuple[str, dict[str, Any]]:
    """The latent id and gym.make kwargs for ``args``, building the tiny pipeline if needed."""
    from latent_gym.latent_envs import latent_env_id

    lam, decoder = latent_space_dirs(args.lam, args.decoder, args.pipeline, args.env_id, args.seed, args.out)
    kwargs = {"lam": str(lam), "decoder": str(decoder), "obs_type": args.obs_type, "image_size": args.image_size}
    return latent_env_id(args.env_id), kwargs
