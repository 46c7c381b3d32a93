"""``latent-gym demo``: the whole pipeline on an embedded default, in a few minutes on a CPU.

collect expert episodes -> train a small LAPO -> fit a latent-to-action decoder -> score the LAM
inside an env loop -> proxy-metric table, predicted-vs-real frames PNG and a Markdown summary.
Every stage resumes: rerunning the same command skips finished work.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class DemoConfig:
    """The embedded default of the main job; every field is a flag of ``latent-gym demo``."""

    out: str = "runs/demo"
    """Output folder: data/, lam/, decoder.safetensors, proxy_metrics.json, predictions.png, summary.md."""
    env: str = "latent_gym/FrankaLiftCube-v0"
    """Task whose expert episodes are recorded and in whose loop the LAM is scored."""
    episodes: int = 24
    """Noisy-expert episodes to record (10% are held out for validation and scoring)."""
    noise: float = 0.1
    """Std of the Gaussian noise on the expert's normalized actions (diverse data)."""
    expert_style: str = "fast"
    """Pace of the scripted expert. ``fast`` keeps the main job a few CPU minutes long (human-paced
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
    score_episodes: int = 4
    """Episodes of the env loop scored with ScoreLatentActions (seeds after the recorded ones)."""
    seed: int = 0
    """Seed of collection, training and scoring."""

    def __post_init__(self):
        for name in ("episodes", "image_size", "steps", "batch_size", "latent_dim", "score_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.episodes < 2:
            raise ValueError(f"episodes must be at least 2 (one is held out), got {self.episodes!r}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    defaults = DemoConfig()
    for name, value in asdict(defaults).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value, help=f"default {value!r}")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")


def _run_command(argv: list[str]) -> None:
    from latent_gym.cli import main

    print(f"\n$ latent-gym {' '.join(argv)}", flush=True)
    status = main(argv)
    if status:  # the subcommand has already said why, in one line
        raise SystemExit(status)


def score_in_env_loop(config: DemoConfig, lam) -> list[dict]:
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


def plot_predictions(lam, data: Path, out: Path, count: int = 6, seed: int = 0) -> Path:
    """PNG grid of held-out o_t, real o_t+1, the FDM's prediction and the error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latent_gym.data import load_transitions

    transitions = load_transitions(data, split="val", seed=seed)
    moving = np.flatnonzero(np.any(transitions.obs != transitions.next_obs, axis=(1, 2, 3)))
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(moving, size=min(count, len(moving)), replace=False))
    obs, next_obs = transitions.obs[index], transitions.next_obs[index]
    predicted = lam.predict(obs, lam.encode(obs, next_obs))
    columns = [("o_t", obs / 255.0), ("real o_t+1", next_obs / 255.0), ("predicted o_t+1", predicted),
               ("|error| x4", np.clip(4 * np.abs(predicted - next_obs / 255.0), 0, 1))]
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


def _summary_markdown(config: DemoConfig, table: str, loop: list[dict], decoder_report: dict) -> str:
    from latent_gym.metrics.proxy import metric_cell

    episodes = [entry for entry in loop if "probes" not in entry]
    probes = next(entry["probes"] for entry in loop if "probes" in entry)
    gain_columns = ("ssim_gain", ("ssim_gain_mean", "ssim_gain_median"), "mse_gain", ("mse_gain_mean", "mse_gain_median"))
    rows = ["| Episode | Steps | Scored | Identical frames | SSIM gain | SSIM gain per-pair mean / median | MSE gain | "
            "MSE gain per-pair mean / median | Success |", "|---|---|---|---|---|---|---|---|---|"]
    for number, entry in enumerate(episodes):
        gains = " | ".join(metric_cell(entry, key) for key in gain_columns)
        rows.append(f"| {number} | {entry['steps']} | {entry['scored_steps']} | {entry['identical_frame_steps']} | "
                    f"{gains} | {entry['is_success']} |")
    probe_line = ("Probes on the loop's own (z, a) pairs: need 2 scored episodes or more (whole episodes are held out)."
                  if probes is None else
                  f"Probes on the loop's own (z, a) pairs ({probes['probe_train_pairs']} to fit, {probes['probe_held_out_pairs']} "
                  f"of {probes['probe_held_out_episodes']} held-out episode(s); few pairs, so a rough figure): "
                  f"linear {probes['linear_probe']:.4f}, MLP {probes['mlp_probe']:.4f} (held-out MSE).")
    val = decoder_report.get("val") or {}
    return "\n".join([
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
    ])


def run(args: argparse.Namespace) -> int:
    config = DemoConfig(**{name: getattr(args, name) for name in DemoConfig.__dataclass_fields__})
    import gymnasium as gym

    gym.spec(config.env)  # an unknown id or an env module that does not import fails before anything is written
    out = Path(config.out)
    existed = out.exists()
    data, lam_dir, decoder = out / "data", out / "lam", out / "decoder.safetensors"
    quiet = ["--no-progress"] if args.no_progress else []
    try:
        _run_command(["collect", "--env", config.env, "--policy", "expert", "--episodes", str(config.episodes),
                      "--noise", str(config.noise), "--expert-style", config.expert_style, "--seed", str(config.seed), "--image-size", str(config.image_size),
                      "--out", str(data), "--resume", *quiet])
    except SystemExit:
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # collect left nothing behind; neither does the demo
        raise
    train = ["train-lam", "--data", str(data), "--paradigm", "lapo", "--regularizer", config.regularizer,
             "--latent-dim", str(config.latent_dim), "--steps", str(config.steps), "--batch-size", str(config.batch_size),
             "--seed", str(config.seed), "--val-every", "0", "--out", str(lam_dir), *quiet]
    if (lam_dir / "config.json").exists():
        train.append("--resume")
    _run_command(train)
    _run_command(["fit-decoder", "--lam", str(lam_dir), "--data", str(data), "--out", str(decoder),
                  "--env", config.env, "--seed", str(config.seed), *quiet])
    _run_command(["score", "--lam", str(lam_dir), "--data", str(data), "--json", str(out / "proxy_metrics.json"), "--force", *quiet])

    from latent_gym.decoders import read_decoder_json
    from latent_gym.lam import load
    from latent_gym.metrics.proxy import markdown_table

    lam = load(lam_dir)
    scores = json.loads((out / "proxy_metrics.json").read_text())
    table = markdown_table(scores["results"])
    print(f"\nscoring {config.score_episodes} expert episodes of {config.env} inside the env loop", flush=True)
    loop = score_in_env_loop(config, lam)
    (out / "env_loop_metrics.json").write_text(json.dumps(loop, indent=2))
    png = plot_predictions(lam, data, out, seed=config.seed)
    decoder_report = read_decoder_json(decoder)["report"]
    summary = _summary_markdown(config, table, loop, decoder_report)
    (out / "summary.md").write_text(summary)
    print("\n" + summary)
    print(f"wrote {out / 'summary.md'}, {png}, {out / 'proxy_metrics.json'}")
    return 0
