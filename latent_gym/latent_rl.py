"""What RL in a latent action space needs beside the wrappers (used by examples/*_latent.py).

- :func:`build_tiny_pipeline`: expert episodes -> a small LAPO -> a decoder, each stage
  skipped when its output exists (so reruns resume), through the library's own APIs.
- :class:`SuccessRateCallback`: a stable-baselines3 callback that reads ``info["is_success"]``
  at episode ends, logs ``rollout/success_rate`` and keeps the curve.
- :func:`parse_dataclass_args`: argparse flags from a dataclass of arguments (CleanRL style).
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


def parse_dataclass_args(cls: type, argv: list[str] | None = None):
    """Parse ``--field-name VALUE`` flags into an instance of the dataclass ``cls``.

    ``--help`` shows each field's docstring and default; booleans take ``true``/``false``;
    ``X | None`` fields take ``none`` for None.
    """
    hints = typing.get_type_hints(cls)
    docs = _field_docstrings(cls)
    parser = argparse.ArgumentParser(description=(cls.__doc__ or "").strip())
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        options = [arg for arg in typing.get_args(kind) if arg is not type(None)]
        base = options[0] if options else kind
        parser.add_argument(
            f"--{field.name.replace('_', '-')}", type=_converter(base, optional=type(None) in typing.get_args(kind)),
            default=field.default, help=f"{docs.get(field.name, '')} (default: {field.default!r})",
        )  # fmt: skip
    return cls(**vars(parser.parse_args(argv)))


def _field_docstrings(cls: type) -> dict[str, str]:
    """The string literal under each annotated field, read from the source of cls and its bases."""
    import ast
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__[:-1]):
        try:
            body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body
        except (OSError, TypeError, IndexError):
            continue
        for node, following in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(following, ast.Expr):
                if isinstance(following.value, ast.Constant) and isinstance(following.value.value, str):
                    docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def _converter(base: type, optional: bool):
    def convert(text: str):
        if optional and text.lower() == "none":
            return None
        if base is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
            return text.lower() in ("true", "1")
        return base(text)

    return convert


@dataclass
class LatentRLArgs:
    """Arguments every latent-space RL example shares (each script subclasses it)."""

    env_id: str = "latent_gym/FrankaLiftCube-v0"
    """Physical task; the agent acts in latent_gym/Latent-<Task>."""
    lam: str | None = None
    """LAM checkpoint directory; with --lam or --decoder unset, a tiny pipeline is built under --out."""
    decoder: str | None = None
    """Decoder checkpoint (latent-gym fit-decoder --out)."""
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
    """Output folder: training_curve.png, results.json, the agent, and the tiny pipeline."""
    pipeline_episodes: int = 8
    """Tiny pipeline: expert episodes to record."""
    pipeline_image_size: int = 32
    """Tiny pipeline: frame side of the recording and the LAM."""
    pipeline_lam_steps: int = 200
    """Tiny pipeline: LAM training steps."""
    pipeline_decoder_steps: int = 500
    """Tiny pipeline: decoder fitting steps."""
    threads: int = 1
    """torch threads (1 is fastest for small models on a shared CPU)."""

    def __post_init__(self) -> None:
        if self.obs_type not in ("state", "pixels"):
            raise ValueError(f"obs_type must be 'state' or 'pixels', got {self.obs_type!r}")
        if self.obs_type == "pixels" and self.image_size < 36:
            raise ValueError(f"SB3's CNN needs images of at least 36x36; got image_size={self.image_size!r}")

    @property
    def policy(self) -> str:
        """SB3 policy name for the observation type."""
        return "MlpPolicy" if self.obs_type == "state" else "MultiInputPolicy"


def latent_env_kwargs(args: LatentRLArgs) -> tuple[str, dict[str, Any]]:
    """The latent id and gym.make kwargs for ``args``, building the tiny pipeline if needed."""
    from latent_gym.latent_envs import latent_env_id

    lam, decoder = args.lam, args.decoder
    if lam is None or decoder is None:
        lam, decoder = build_tiny_pipeline(
            args.env_id, Path(args.out) / "pipeline", episodes=args.pipeline_episodes,
            image_size=args.pipeline_image_size, lam_steps=args.pipeline_lam_steps,
            decoder_steps=args.pipeline_decoder_steps, seed=args.seed,
        )  # fmt: skip
    kwargs = {"lam": str(lam), "decoder": str(decoder), "obs_type": args.obs_type, "image_size": args.image_size}
    return latent_env_id(args.env_id), kwargs


def finish_training(model, callback: SuccessRateCallback, args: LatentRLArgs, env_id: str, env_kwargs: dict, name: str) -> float:
    """Save the agent, evaluate it, write the curve PNG and results.json; returns the success rate."""
    import gymnasium as gym

    out = Path(args.out)
    model.save(out / f"{name.lower()}_agent")
    env = gym.make(env_id, **env_kwargs)
    try:
        final = evaluate_success_rate(model, env, args.eval_episodes, seed=args.seed + 10_000)
    finally:
        env.close()
    png = save_training_report(callback.curve, final, out, f"{name} in the latent space of {args.env_id}",
                               {"args": dataclasses.asdict(args)})  # fmt: skip
    print(f"final success rate over {args.eval_episodes} episodes: {final:.2f}; curve: {png}")
    return final


def build_tiny_pipeline(
    env_id: str,
    out: str | Path,
    episodes: int = 8,
    image_size: int = 32,
    latent_dim: int = 8,
    lam_steps: int = 200,
    decoder_steps: int = 500,
    noise: float = 0.2,
    seed: int = 0,
    progress: bool = True,
) -> tuple[Path, Path]:
    """Collect noisy-expert episodes of ``env_id``, train a small LAPO+VAE on them and fit an
    MLP decoder; returns (LAM checkpoint directory, decoder checkpoint path) under ``out``."""
    from latent_gym.data import CollectConfig, collect
    from latent_gym.decoders import FitConfig, fit_decoder_on_dataset, read_decoder_json, save_decoder
    from latent_gym.lam import LAMConfig
    from latent_gym.training import TrainConfig, train

    out = Path(out)
    data, lam_dir, decoder_path = out / "data", out / "lam", out / "decoder.safetensors"
    collect(CollectConfig(
        env_id=env_id, out=str(data), episodes=episodes, policy="expert", noise=noise, seed=seed,
        image_size=image_size, resume=True, show_progress=progress,
    ))  # fmt: skip
    train(
        TrainConfig(data=str(data), out=str(lam_dir), steps=lam_steps, batch_size=16, val_every=0, seed=seed,
                    resume=(lam_dir / "config.json").exists(), progress=progress),
        LAMConfig(paradigm="lapo", regularizer="vae", latent_dim=latent_dim, image_size=image_size, width=16),
    )  # fmt: skip
    try:
        read_decoder_json(decoder_path)
    except (FileNotFoundError, ValueError):
        decoder, report = fit_decoder_on_dataset(
            lam_dir, data, hidden_sizes=(128, 128), fit=FitConfig(steps=decoder_steps, seed=seed), progress=progress
        )
        save_decoder(decoder, decoder_path, report)
    return lam_dir, decoder_path


class SuccessRateCallback(BaseCallback):
    """Log the success rate of finished episodes (``info["is_success"]`` at their last step).

    ``curve`` holds ``(timesteps, success rate over the last `window` episodes)`` after every
    finished episode; the same value goes to SB3's logger as ``rollout/success_rate``.
    """

    def __init__(self, window: int = 20, verbose: int = 0):
        super().__init__(verbose)
        self.recent: deque[float] = deque(maxlen=window)
        self.curve: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.recent.append(float(bool(info.get("is_success", False))))
                self.curve.append((self.num_timesteps, sum(self.recent) / len(self.recent)))
        if self.recent:
            self.logger.record("rollout/success_rate", self.curve[-1][1])
        return True


def evaluate_success_rate(model, env, episodes: int, seed: int = 10_000) -> float:
    """Fraction of ``episodes`` the deterministic policy solves (``info["is_success"]``)."""
    successes = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                successes += bool(info.get("is_success", False))
                break
    return successes / episodes


def save_training_report(curve: list[tuple[int, float]], final_success_rate: float, out: Path, title: str, extra: dict[str, Any]) -> Path:
    """Write ``training_curve.png`` (success rate vs timesteps) and ``results.json`` under ``out``."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    figure, axis = plt.subplots(figsize=(6, 3.4))
    if curve:
        steps, rates = zip(*curve)
        axis.plot(steps, rates, label="training episodes (rolling)")
    axis.axhline(final_success_rate, color="tab:green", linestyle="--", label=f"final eval {final_success_rate:.2f}")
    axis.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    axis.set_title(title, fontsize=9)
    axis.legend(fontsize=8)
    figure.tight_layout()
    png = out / "training_curve.png"
    figure.savefig(png, dpi=100)
    plt.close(figure)
    results = {"final_success_rate": final_success_rate, "curve": [list(point) for point in curve], **extra}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    return png
