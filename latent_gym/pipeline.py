"""The whole pipeline as one library call: collect -> train a LAM -> fit a decoder -> score.

:func:`run_pipeline` calls the library functions behind the ``latent-gym`` commands (collect,
train, fit and save a decoder, score checkpoints) and prints and writes what each command does.
``latent-gym demo`` is this pipeline on its default config plus :func:`write_summary`; the RL
examples build their tiny LAM and decoder with it. Every stage resumes: rerunning with the same
config keeps the recorded episodes and the training steps already done.

Under ``out``: ``data/`` (the recording), ``lam/`` (the LAM checkpoint and its training curve),
``decoder/`` (the latent-to-action decoder) and, when scoring, ``proxy_metrics.json`` and
``env_loop_metrics.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from latent_gym.config_checks import check_choice, check_int, check_number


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
        from latent_gym.envs import EXPERT_STYLES

        for name in ("image_size", "steps", "batch_size", "latent_dim", "decoder_steps", "score_episodes"):
            check_int(name, getattr(self, name))
        check_int("episodes", self.episodes, minimum=2)  # one is held out
        check_number("noise", self.noise, minimum=0.0)
        check_choice("expert_style", self.expert_style, EXPERT_STYLES)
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

    from latent_gym.data import CollectConfig, collect
    from latent_gym.decoders import FitConfig, fit_decoder_on_dataset, format_decoder_fit, save_decoder
    from latent_gym.envs.registration import env_action_shape
    from latent_gym.metrics import markdown_table
    from latent_gym.scoring import ScoreConfig, score_checkpoints
    from latent_gym.training import TrainConfig, train
    from latent_gym.training.summary import format_training

    gym.spec(config.env)  # an unknown id or an env module that does not import fails before anything is written
    out = Path(out)
    existed = out.exists()
    data, lam_dir, decoder_dir = out / "data", out / "lam", out / "decoder"
    _announce("collect")
    try:
        recorded = collect(CollectConfig(
            env_id=config.env, out=str(data), episodes=config.episodes, policy="expert", noise=config.noise,
            expert_style=config.expert_style, seed=config.seed, image_size=config.image_size, resume=True, show_progress=config.progress,
        ))  # fmt: skip
    except BaseException:
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # collect left nothing behind; neither does the pipeline
        raise
    print(recorded.summary())
    # A stop signal raises Stopped out of any stage, so no later stage starts.
    _announce("train-lam")
    trained = train(
        TrainConfig(data=str(data), out=str(lam_dir), steps=config.steps, batch_size=config.batch_size, seed=config.seed,
                    val_every=0, resume=(lam_dir / "config.json").exists(), progress=config.progress),
        config.lam_config(),
    )  # fmt: skip
    print(format_training(trained))
    _announce("fit-decoder")
    decoder, report = fit_decoder_on_dataset(
        str(lam_dir), str(data), hidden_sizes=config.decoder_hidden_sizes, fit=FitConfig(steps=config.decoder_steps, seed=config.seed),
        progress=config.progress, env_action_shape=env_action_shape(config.env),
    )  # fmt: skip
    print(format_decoder_fit(decoder, save_decoder(decoder, decoder_dir, report)))
    if not config.score:
        return PipelineResult(data, lam_dir, decoder_dir, None, None)
    metrics_path = out / "proxy_metrics.json"
    _announce("score")
    scores = score_checkpoints(
        ScoreConfig(lam=(str(lam_dir),), data=str(data), json=str(metrics_path), force=True, progress=config.progress)
    )
    print(markdown_table(scores))
    from latent_gym.lam import load

    print(f"\nscoring {config.score_episodes} expert episodes of {config.env} inside the env loop", flush=True)
    loop = score_in_env_loop(config, load(lam_dir))
    (out / "env_loop_metrics.json").write_text(json.dumps(loop, indent=2))
    return PipelineResult(data, lam_dir, decoder_dir, json.loads(metrics_path.read_text()), loop)


def _announce(stage: str) -> None:
    """The header of a stage's output: its lines are the ``latent-gym <stage>`` command's."""
    print(f"\n== latent-gym {stage} ==", flush=True)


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


def write_summary(config: PipelineConfig, result: PipelineResult, out: str | Path) -> tuple[str, Path]:
    """``summary.md`` and ``predictions.png`` of a scored run into ``out`` (the demo's report); returns
    the summary's text and the PNG's path."""
    from latent_gym.decoders import read_decoder_info
    from latent_gym.lam import load
    from latent_gym.metrics.proxy import markdown_table

    out = Path(out)
    table = markdown_table(result.proxy_metrics["results"])
    png = plot_predictions(load(result.lam), result.data, out, seed=config.seed)
    decoder_report = read_decoder_info(result.decoder)["extra"]["report"]
    summary = summary_markdown(config, table, result.env_loop, decoder_report)
    (out / "summary.md").write_text(summary)
    return summary, png


def plot_predictions(lam, data: Path, out: Path, count: int = 6, seed: int = 0) -> Path:
    """PNG grid of held-out o_t, real o_t+1, the FDM's prediction and the error."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latent_gym.data import load_transitions

    transitions = load_transitions(data, split="val", seed=seed)
    moving = np.flatnonzero(np.any(transitions.obs != transitions.next_obs, axis=(1, 2, 3)))
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(moving, size=min(count, len(moving)), replace=False))
    obs, next_obs = transitions.obs[index], transitions.next_obs[index]
    predicted = lam.predict(obs, lam.encode(obs, next_obs))
    columns = [
        ("o_t", obs / 255.0),
        ("real o_t+1", next_obs / 255.0),
        ("predicted o_t+1", predicted),
        ("|error| x4", np.clip(4 * np.abs(predicted - next_obs / 255.0), 0, 1)),
    ]
    figure, axes = plt.subplots(len(index), len(columns), figsize=(2.2 * len(columns), 2.2 * len(index)), squeeze=False)
    for row in range(len(index)):
        for column, (title, images) in enumerate(columns):
            axes[row, column].imshow(images[row])
            axes[row, column].set_axis_off()
            if row == 0:
                axes[row, column].set_title(title, fontsize=9)
    figure.tight_layout()
    path = out / "predictions.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def summary_markdown(config: PipelineConfig, table: str, loop: list[dict], decoder_report: dict) -> str:
    """``summary.md``: the proxy-metric table, the env-loop scores and probes, the decoder's error."""
    from latent_gym.metrics.proxy import metric_cell

    episodes = [entry for entry in loop if "probes" not in entry]
    probes = next(entry["probes"] for entry in loop if "probes" in entry)
    gain_columns = ("ssim_gain", ("ssim_gain_mean", "ssim_gain_median"), "mse_gain", ("mse_gain_mean", "mse_gain_median"))
    rows = [
        "| Episode | Steps | Scored | Identical frames | SSIM gain | SSIM gain per-pair mean / median | MSE gain | "
        "MSE gain per-pair mean / median | Success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for number, entry in enumerate(episodes):
        gains = " | ".join(metric_cell(entry, key) for key in gain_columns)
        rows.append(
            f"| {number} | {entry['steps']} | {entry['scored_steps']} | {entry['identical_frame_steps']} | "
            f"{gains} | {entry['is_success']} |"
        )
    probe_line = (
        "Probes on the loop's own (z, a) pairs: need 2 scored episodes or more (whole episodes are held out)."
        if probes is None
        else f"Probes on the loop's own (z, a) pairs ({probes['probe_train_pairs']} to fit, {probes['probe_held_out_pairs']} "
        f"of {probes['probe_held_out_episodes']} held-out episode(s); few pairs, so a rough figure): "
        f"linear {probes['linear_probe']:.4f}, MLP {probes['mlp_probe']:.4f} (held-out MSE)."
    )
    val = decoder_report.get("val") or {}
    return "\n".join(
        [
            f"# latent-gym demo: {config.env}",
            "",
            f"LAPO + {config.regularizer}, d_z={config.latent_dim}, {config.steps} steps on {config.episodes} noisy-expert episodes "
            f"at {config.image_size}x{config.image_size}.",
            "",
            "## Proxy metrics on held-out episodes (`latent-gym score`)",
            "",
            "SSIM gain and MSE gain are pooled (summed numerators over summed denominators, robust to near-static "
            "pairs; the composite uses them), with the per-pair mean / median beside them.",
            "",
            table,
            "",
            "## Scored inside the env loop (`ScoreLatentActions`)",
            "",
            *rows,
            "",
            probe_line,
            "",
            "## Latent-to-action decoder (`latent-gym fit-decoder`)",
            "",
            f"Held-out physical-action MSE: {val.get('mse', float('nan')):.4f} "
            f"(predicting the mean action: {decoder_report.get('val_mean_action_mse') or float('nan'):.4f}).",
            "",
            "![predicted vs real next frames](predictions.png)",
            "",
        ]
    )
