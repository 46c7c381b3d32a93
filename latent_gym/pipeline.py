"""The demo's pipeline as a plan of cached stages: collect -> train a LAM -> fit a decoder -> score.

:func:`add_pipeline` adds the stages to a :class:`~latent_gym.study.plan.StageGraph` (the RL
benchmark adds one pipeline per task to its own plan); :func:`run_pipeline` runs them with the
study's runner (:func:`~latent_gym.study.backends.run_stages`, in this process by default) and
prints what the ``latent-gym`` commands behind the stages print. ``latent-gym demo`` is this
pipeline on its default config plus :func:`write_summary`; the RL examples build their tiny LAM
and decoder with it. A stage's key is the hash of its config and its inputs' keys, so rerunning
with the same config reuses the finished stages and resumes an interrupted one (the recorded
episodes, the LAM's training steps); changing a setting reruns only the stages that depend on it.

Under ``out``::

    stages/<kind>/<key>/     the stages (stage.json, output/, log.txt: latent_gym.study.cache)
    data/                    -> stages/collect/<key>/output   (the recording)
    lam/                     -> stages/lam/<key>/output       (the LAM checkpoint and its training curve)
    decoder/                 -> stages/decoder/<key>/output   (the latent-to-action decoder)
    env_loop_metrics.json    -> stages/loop_score/<key>/output/env_loop_metrics.json   (scored)
    proxy_metrics.json       the score stage's metrics, by checkpoint (scored)

The arrows are relative symbolic links, repointed to the stages of the last run.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from latent_gym.config_checks import check_choice, check_int, check_number

if TYPE_CHECKING:
    from latent_gym.study.plan import StageGraph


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
    """Print the runner's ``[start]`` and ``[done k/n]`` line of every stage (stderr)."""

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
class PipelineStages:
    """The keys of a pipeline's stages in a :class:`~latent_gym.study.plan.StageGraph`."""

    data: str
    """``collect``: the noisy-expert recording."""
    lam: str
    """``lam``: the LAM trained on it."""
    decoder: str
    """``decoder``: the latent-to-action decoder fitted on the LAM's latents of the recording."""
    score: str | None = None
    """``score``: the LAM's proxy metrics on the held-out episodes (None unscored)."""
    loop_score: str | None = None
    """``loop_score``: the LAM scored inside the env loop (None unscored)."""


def add_pipeline(graph: StageGraph, config: PipelineConfig) -> PipelineStages:
    """Add the stages of ``config`` to ``graph`` (scoring ones only with ``config.score``)."""
    from latent_gym.decoders import FitConfig
    from latent_gym.scoring import ScoreSettings
    from latent_gym.study.plan import lam_stage_config

    task = config.env.rpartition("/")[2]
    collect = {"env_id": config.env, "episodes": config.episodes, "policy": "expert", "noise": config.noise,
               "expert_style": config.expert_style, "seed": config.seed, "image_size": config.image_size}  # fmt: skip
    data = graph.add("collect", f"collect {task} ({config.episodes} episodes)", collect)
    lam_config = lam_stage_config(
        config.lam_config(), steps=config.steps, batch_size=config.batch_size, seed=config.seed, val_every=0
    )
    lam = graph.add("lam", f"lam {task} lapo {config.regularizer} d{config.latent_dim}", lam_config, {"videos": data})
    fit = dataclasses.asdict(FitConfig(steps=config.decoder_steps, seed=config.seed))
    decoder_config = {"env_id": config.env, "kind": "mlp", "hidden_sizes": list(config.decoder_hidden_sizes), "fit": fit}
    decoder = graph.add("decoder", f"decoder {task}", decoder_config, {"lam": lam, "data": data})
    if not config.score:
        return PipelineStages(data, lam, decoder)
    score = graph.add("score", f"score {task}", dataclasses.asdict(ScoreSettings()), {"lam": lam, "probe": data})
    loop = {"env_id": config.env, "image_size": config.image_size, "episodes": config.score_episodes,
            "first_seed": config.seed + config.episodes, "noise": config.noise, "expert_style": config.expert_style}  # fmt: skip
    loop_score = graph.add("loop_score", f"loop_score {task}", loop, {"lam": lam})
    return PipelineStages(data, lam, decoder, score, loop_score)


@dataclass(frozen=True)
class PipelineResult:
    """Where the pipeline's outputs are, and its scores."""

    data: Path
    """The recording (``out/data``)."""
    lam: Path
    """The LAM checkpoint directory (``out/lam``)."""
    decoder: Path
    """The decoder checkpoint directory (``out/decoder``)."""
    proxy_metrics: dict | None
    """``proxy_metrics.json``: the score settings and, by checkpoint, the LAM's metrics on the held-out episodes (None unscored)."""
    env_loop: list[dict] | None
    """One ``info["lam_metrics"]`` per scored env-loop episode, then ``{"probes": ...}``."""


class PipelineFailed(RuntimeError):
    """A stage of the pipeline failed (its log says why); the finished stages are kept."""


LINKS = ("data", "lam", "decoder")
"""``out/<role>`` links to the output of the pipeline's stage of that role."""
LOOP_LINK = "env_loop_metrics.json"
PROXY_FILE = "proxy_metrics.json"


def run_pipeline(
    config: PipelineConfig, out: str | Path, backend=None, log: Callable[[str], None] | None = None
) -> PipelineResult:
    """Run the stages of ``config`` into ``out`` (see the module's docstring) and print what the
    commands behind them print. ``backend``: a :func:`~latent_gym.study.backends.make_backend`
    backend (default: this process, with torch's default thread count); ``log``: where the
    runner's ``[start]``/``[done k/n]`` lines go (default: stderr with ``config.progress``, else
    failures only). A stop signal raises :class:`~latent_gym.stops.Stopped` (the stopped stage
    resumes on the next run); a failed stage raises :class:`PipelineFailed`."""
    import gymnasium as gym

    from latent_gym.study.backends import make_backend, run_stages
    from latent_gym.study.plan import StageGraph

    gym.spec(config.env)  # an unknown id or an env module that does not import fails before anything is written
    out = Path(out)
    _check_links(out)
    graph = StageGraph()
    stages = add_pipeline(graph, config)
    if backend is None:
        import torch

        backend = make_backend("local", threads=torch.get_num_threads())
    try:
        states = run_stages(out, list(graph.stages.values()), backend, pipeline_resources(graph), log or _log(config.progress))
    finally:
        _link_outputs(out, graph, stages)
    failed = [graph.stages[key] for key, state in states.items() if state == "failed"]
    if failed:
        from latent_gym.study.cache import log_path

        raise PipelineFailed("; ".join(f"stage {stage.name!r} failed (log: {log_path(out, stage)})" for stage in failed))
    return _report(config, out, graph, stages)


def pipeline_resources(graph: StageGraph) -> dict:
    """One CPU per stage (the backend's ``threads`` sets torch's threads); the LAM trains on the GPU where there is one."""
    import torch

    from latent_gym.study.spec import Resources

    gpus = 1 if torch.cuda.is_available() else 0
    return {stage.kind: Resources(num_gpus=gpus if stage.kind == "lam" else 0) for stage in graph.stages.values()}


def _log(progress: bool) -> Callable[[str], None]:
    def log(line: str) -> None:
        if progress or line.startswith(("[failed", "[blocked")):
            print(line, file=sys.stderr, flush=True)

    return log


def _check_links(out: Path) -> None:
    for name in LINKS:
        path = out / name
        if path.exists() and not path.is_symlink():
            raise ValueError(
                f"{path} is a folder, not a link into {out / 'stages'}: it was written by an older latent-gym; "
                "remove it or pass another --out"
            )


def _link(out: Path, name: str, target: Path) -> None:
    """``out/name`` -> ``target``, a relative symbolic link (swapped in whole)."""
    relative = os.path.relpath(target, out)
    path = out / name
    if path.is_symlink() and os.readlink(path) == relative:
        return
    temporary = out / f".{name}.link"
    temporary.unlink(missing_ok=True)
    temporary.symlink_to(relative, target_is_directory=target.is_dir())
    os.replace(temporary, path)


def _link_outputs(out: Path, graph: StageGraph, stages: PipelineStages) -> None:
    """Link the outputs of the finished stages (after a stop too: the recording is there to look at)."""
    from latent_gym.study.cache import is_done, output_dir
    from latent_gym.study.pipeline_stages import LOOP_FILE

    for role in LINKS:
        stage = graph.stages[getattr(stages, role)]
        if is_done(out, stage):
            _link(out, role, output_dir(out, stage))
    if stages.loop_score is not None and is_done(out, graph.stages[stages.loop_score]):
        _link(out, LOOP_LINK, output_dir(out, graph.stages[stages.loop_score]) / LOOP_FILE)


def _final_validation(lam_dir: Path) -> dict:
    """The last validation record of a LAM's metrics.jsonl, in the order the trainer wrote it
    (the stage's record sorts its keys)."""
    from latent_gym.training.loop import METRICS_FILE

    records = [json.loads(line) for line in (lam_dir / METRICS_FILE).read_text().splitlines() if line.strip()]
    final = next(record for record in reversed(records) if record["split"] == "val")
    return {key: value for key, value in final.items() if key not in ("split", "step")}


def _announce(stage: str) -> None:
    """The header of a stage's output: its lines are the ``latent-gym <stage>`` command's."""
    print(f"\n== latent-gym {stage} ==", flush=True)


def _report(config: PipelineConfig, out: Path, graph: StageGraph, stages: PipelineStages) -> PipelineResult:
    """Print what each command prints, from the stages' records; write ``proxy_metrics.json``."""
    from latent_gym.data import CollectResult
    from latent_gym.decoders import format_decoder_fit, load_decoder
    from latent_gym.metrics import markdown_table
    from latent_gym.study.cache import read_record
    from latent_gym.training.summary import format_training
    from latent_gym.training.trainer import TrainResult

    def result(key: str) -> dict:
        return read_record(out, graph.stages[key])["result"]

    data, lam_dir, decoder_dir = (out / name for name in LINKS)
    _announce("collect")
    collected = result(stages.data)  # its last attempt recorded the episodes the earlier ones had not
    total, recorded = collected["episodes"], collected["recorded"]
    print(CollectResult(recorded, total - recorded, total, str(data)).summary())
    _announce("train-lam")
    steps = result(stages.lam)["steps"]
    stop_reason = "completed" if steps >= config.steps else "time_budget"
    print(format_training(TrainResult(steps, stop_reason, lam_dir, _final_validation(lam_dir))))
    _announce("fit-decoder")
    print(format_decoder_fit(load_decoder(decoder_dir), decoder_dir))
    if not config.score:
        return PipelineResult(data, lam_dir, decoder_dir, None, None)
    _announce("score")
    scores = {str(lam_dir): result(stages.score)}
    proxy = {"settings": {**graph.stages[stages.score].config, "data": str(data)}, "results": scores}
    (out / PROXY_FILE).write_text(json.dumps(proxy, indent=2))
    print(markdown_table(scores))
    print(f"\nscoring {config.score_episodes} expert episodes of {config.env} inside the env loop", flush=True)
    loop = json.loads((out / LOOP_LINK).read_text())
    return PipelineResult(data, lam_dir, decoder_dir, proxy, loop)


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
