"""PPO in a LAM's latent action space against the physical one, at equal env-step budgets.

Per task (state observations, ``latent_gym.rl.PPOConfig``'s hyper-parameters, 4 sub-envs,
VecNormalize), settings that differ only in ``--space``:

- ``physical``: PPO from scratch on the task's 7-D end-effector actions;
- ``latent``: PPO from scratch on the unit box of the latent space, decoded by a frozen decoder;
- ``latent-bc``: the same latent space, the actor first behaviour-cloned on IDM-labelled expert
  states (``latent_gym.rl.bc``), then fine-tuned by PPO (LAPO's Stage 3, decoder frozen);
- ``latent-bc-online`` (not run by default): the same start with the decoder trained online, as
  part of the actor (``latent_gym.rl.policies.DecodedActorPolicy``).

The LAM and decoder come from ``latent_gym.pipeline.run_pipeline`` (noisy fast-expert episodes at
64 px, LAPO + VAE) under ``--work-dir/<task>/pipeline``, or from ``--lam``/``--decoder``. Each
run evaluates its deterministic policy on the fixed seeds (``latent_gym.evaluation.eval_seeds``)
before training and every ``--eval-every`` env steps, and writes its record (curve, settings,
speed) to ``--results-dir/<name>_runs/<task>/<space>/seed<k>.json`` when it ends: records are
small and committed with the results, so a later session or another machine (where ``runs/`` is
gone) rebuilds the table and skips the runs already written with the same settings (budget,
evaluation, PPO, cloning). A run saves its agent after every evaluation under
``--work-dir/<task>/<space>/seed<k>/``, so an interrupted one continues from its last evaluation.
After every run the learning-curve PNG per task and the Markdown table are rewritten under
``benchmarks/results/`` (``--name``).

    python benchmarks/rl_latent_vs_physical.py                    # LiftCube x 3 seeds, OpenDrawer x 1
    python benchmarks/rl_latent_vs_physical.py --tasks FrankaLiftCube:1 --steps 20000 --eval-every 10000 \\
        --eval-episodes 4 --pipeline-episodes 4 --pipeline-steps 20 --bc episodes=3 --name quick --work-dir runs/quick
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import numpy as np

from latent_gym.rl.ppo import SPACES

RESULTS = Path(__file__).resolve().parent / "results"
COLOURS = {"physical": "tab:blue", "latent": "tab:orange", "latent-bc": "tab:green", "latent-bc-online": "tab:red"}


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["FrankaLiftCube:3", "FrankaOpenDrawer:1"],
                        help="TASK[:SEEDS] (latent_gym/TASK-v0; seeds 0..SEEDS-1, default 1)")  # fmt: skip
    parser.add_argument("--spaces", nargs="+", default=list(SPACES[:3]), choices=SPACES,
                        help="settings to train (latent-bc-online: the decoder trained with the policy)")  # fmt: skip
    parser.add_argument(
        "--seeds", nargs="+", type=int, help="train only these seeds of each task (parallel processes split the seeds)"
    )
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps of every run")
    parser.add_argument("--eval-every", type=int, default=100_000, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=30, help="fixed-seed episodes per evaluation")
    parser.add_argument("--work-dir", default="runs/rl_latent_vs_physical", help="pipelines and agent checkpoints (reused)")
    parser.add_argument("--lam", help="LAM checkpoint for every task (default: one pipeline per task)")
    parser.add_argument("--decoder", help="decoder checkpoint for every task (with --lam)")
    parser.add_argument("--pipeline-episodes", type=int, default=60, help="expert episodes of each task's pipeline")
    parser.add_argument("--pipeline-steps", type=int, default=1500, help="LAM training steps of each pipeline")
    parser.add_argument("--pipeline-image-size", type=int, default=64, help="frame side of each pipeline's recordings and LAM")
    parser.add_argument("--pipeline-decoder-steps", type=int, default=1000, help="decoder fitting steps of each pipeline")
    parser.add_argument("--bc", nargs="+", default=[], metavar="FIELD=VALUE",
                        help="latent-bc's BCConfig fields, e.g. episodes=600 log_std=-3 critic_warmup=50000")  # fmt: skip
    parser.add_argument("--n-steps", type=int, help="PPO rollout steps per sub-env (default: PPOConfig's)")
    parser.add_argument("--batch-size", type=int, help="PPO minibatch (default: PPOConfig's)")
    parser.add_argument("--max-episode-steps", type=int, help="episode time limit (default: PPOConfig's)")
    parser.add_argument("--ppo", nargs="+", default=[], metavar="FIELD=VALUE",
                        help="other PPOConfig fields, e.g. target_kl=0.05 ent_coef=0.001")  # fmt: skip
    parser.add_argument("--throughput-steps", type=int, default=4000, help="env steps of each random-action throughput timing")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--name", default="rl_latent_vs_physical", help="result file stem under --results-dir")
    parser.add_argument("--results-dir", default=str(RESULTS), help="where the table and the PNGs go")
    parser.add_argument(
        "--report-only", action="store_true", help="rewrite the table and PNGs from the runs on disk; train nothing"
    )
    args = parser.parse_args(argv)
    if (args.lam is None) != (args.decoder is None):
        parser.error("--lam and --decoder go together")
    return args


def task_seeds(spec: str) -> tuple[str, list[int]]:
    name, _, count = spec.partition(":")
    return name, list(range(int(count or 1)))


# ------------------------------------------------------------------------------ the latent space
def latent_space(task: str, args, root: Path) -> tuple[Path, Path]:
    """(LAM, decoder) directories for ``task``: the given ones or the task's own pipeline (resumed)."""
    if args.lam is not None:
        return Path(args.lam), Path(args.decoder)
    from latent_gym.pipeline import PipelineConfig, run_pipeline

    config = PipelineConfig(env=f"latent_gym/{task}-v0", episodes=args.pipeline_episodes, steps=args.pipeline_steps,
                            image_size=args.pipeline_image_size, decoder_steps=args.pipeline_decoder_steps,
                            score=False, progress=False)  # fmt: skip
    out = root / task / "pipeline"
    if not (out / "decoder" / "config.json").is_file():
        print(f"[pipeline] {task}: {config.episodes} episodes, {config.steps} LAM steps -> {out}", flush=True)
    built = run_pipeline(config, out)
    return built.lam, built.decoder


def decoder_report(decoder_dir: Path) -> dict:
    """The decoder's held-out physical-action MSE and its mean-action baseline, as fit-decoder recorded them."""
    from latent_gym.decoders import read_decoder_info

    report = read_decoder_info(decoder_dir).get("extra", {}).get("report", {})
    val = report.get("val") or {}
    return {
        "val_mse": val.get("mse"),
        "val_mse_per_dim": val.get("mse_per_dim"),
        "val_mean_action_mse": report.get("val_mean_action_mse"),
    }


# ------------------------------------------------------------------------------ runs
def with_overrides(config, flag: str, items: list[str], fields: dict | None = None):
    """``config`` with ``fields`` and the ``FIELD=VALUE`` items of ``flag`` (JSON values) replaced."""
    fields = dict(fields or {})
    known = {field.name for field in dataclasses.fields(config)}
    for item in items:
        name, _, value = item.partition("=")
        if name not in known or not value:
            raise SystemExit(f"{flag} {item!r}: expected FIELD=VALUE with FIELD one of {sorted(known)}")
        fields[name] = json.loads(value)  # numbers, true/false, null
    return dataclasses.replace(config, **fields)


def ppo_config(args):
    """``PPOConfig`` with the flags that override it (tiny budgets of a smoke run, ``--ppo``)."""
    from latent_gym.rl.ppo import PPOConfig

    fields = {"n_steps": args.n_steps, "batch_size": args.batch_size, "max_episode_steps": args.max_episode_steps}
    return with_overrides(PPOConfig(), "--ppo", args.ppo, {k: v for k, v in fields.items() if v is not None})


BENCHMARK_BC = {"episodes": 600, "log_std": -3.0, "critic_warmup": 50_000}
"""latent-bc's cloning here, where ``BCConfig``'s defaults differ: on LiftCube 50 fast-expert
episodes (~900 states) clone to 0/30, 600 to 8/30; the clone acting with log std -1 over 32 latent
dimensions solves 0/30, with -3 7/30 (stochastic, 30 fixed seeds)."""


def bc_config(args):
    """latent-bc's ``BCConfig``: ``BENCHMARK_BC`` with ``--bc``'s fields."""
    from latent_gym.rl.bc import BCConfig

    return with_overrides(BCConfig(), "--bc", args.bc, BENCHMARK_BC)


def run_path(root: Path, task: str, space: str, seed: int) -> Path:
    return root / task / space / f"seed{seed}.json"


def records_dir(args) -> Path:
    """Where the finished runs' records and the throughput timings live (beside the table, committed)."""
    return Path(args.results_dir) / f"{args.name}_runs"


def record_path(args, task: str, space: str, seed: int) -> Path:
    return run_path(records_dir(args), task, space, seed)


def run_settings(args, space: str) -> dict:
    """What a finished run in ``space`` must have been trained with to be reused (the cloning only
    for the settings that clone)."""
    settings = {"steps": args.steps, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
                "ppo": dataclasses.asdict(ppo_config(args))}  # fmt: skip
    if space.startswith("latent-bc"):
        settings["bc"] = dataclasses.asdict(bc_config(args))
    return settings


def finished(path: Path, args, space: str, say: bool = True) -> bool:
    """A run written with the same settings (one with other settings is trained again)."""
    if not path.is_file():
        return False
    from latent_gym.rl import bc
    from latent_gym.rl.ppo import fill_fields_added

    saved = json.loads(path.read_text()).get("settings") or {}
    if isinstance(saved.get("ppo"), dict):
        saved = {**saved, "ppo": fill_fields_added(saved["ppo"])}
    episodes = saved.pop("bc_episodes", None)  # written before --bc: BCConfig's defaults but for the episodes
    if episodes is not None and space.startswith("latent-bc"):
        saved["bc"] = {**dataclasses.asdict(bc.BCConfig()), **bc.FIELDS_ADDED, "episodes": episodes}
    elif isinstance(saved.get("bc"), dict):
        saved = {**saved, "bc": fill_fields_added(saved["bc"], bc.FIELDS_ADDED)}
    if saved != json.loads(json.dumps(run_settings(args, space))):
        if say:
            print(f"[rerun] {path}: written with other settings {saved}", flush=True)
        return False
    return True


def train_run(task: str, space: str, seed: int, args, root: Path, lam_dir: Path | None, decoder_dir: Path | None) -> dict:
    """Train one run (checkpoints under ``root``) and write its record under ``records_dir(args)``."""
    from latent_gym.rl.ppo import train_ppo

    lam = decoder = None
    if space != "physical":
        from latent_gym.decoders import load_decoder
        from latent_gym.lam import load

        lam, decoder = load(lam_dir), load_decoder(decoder_dir)
    config, bc = ppo_config(args), bc_config(args)
    print(f"[train] {task} {space} seed {seed}: {args.steps:,} env steps", flush=True)
    started = time.perf_counter()
    model, _, curve, bc_info = train_ppo(f"latent_gym/{task}-v0", space, args.steps, seed, config, lam, decoder, bc,
                                         args.eval_every, args.eval_episodes,
                                         checkpoint_dir=run_path(root, task, space, seed).with_suffix(""))  # fmt: skip
    record = {
        "task": task, "space": space, "seed": seed, "settings": run_settings(args, space), "curve": curve.as_dict(), "bc": bc_info,
        "train_steps_per_s": model.num_timesteps / max(curve.train_seconds, 1e-9),
        "wall_seconds": time.perf_counter() - started, "ppo": dataclasses.asdict(config),
        "lam": None if lam_dir is None else str(lam_dir), "decoder": None if decoder_dir is None else str(decoder_dir),
    }  # fmt: skip
    from latent_gym.atomic_files import write_json

    write_json(record_path(args, task, space, seed), record)
    return record


def throughput(task: str, space: str, args, decoder_dir: Path | None) -> dict:
    """Env steps/s of the training vector env (VecNormalize, sub-envs) under uniform random actions, no learning.

    For the latent spaces also the share of that time spent decoding (the decoder timed alone on
    the same batches): the physics of decoded actions differs from that of uniform physical ones
    (a random latent decodes to a purposeful-looking motion), so the raw rates differ for that
    reason too.
    """
    from latent_gym.rl.ppo import make_training_env

    decoder = None
    if space != "physical":
        from latent_gym.decoders import load_decoder

        decoder = load_decoder(decoder_dir)
    config = ppo_config(args)
    envs = make_training_env(f"latent_gym/{task}-v0", config, 0, decoder)
    rng = np.random.default_rng(0)
    envs.reset()
    rounds = max(1, args.throughput_steps // config.num_envs)
    batches = rng.uniform(-1, 1, (rounds, config.num_envs, envs.action_space.shape[0])).astype(np.float32)
    started = time.perf_counter()
    for actions in batches:
        envs.step(actions)
    seconds = time.perf_counter() - started
    envs.close()
    decode_seconds = 0.0
    if decoder is not None:
        started = time.perf_counter()
        for actions in batches:
            decoder.decode(actions)
        decode_seconds = time.perf_counter() - started
    return {"steps_per_s": rounds * config.num_envs / seconds, "decode_share": decode_seconds / seconds}


def read_speeds(path: Path) -> dict[tuple[str, str], dict]:
    """Throughput per (task, space) as written so far, by this or any process sharing the records."""
    saved = json.loads(path.read_text()) if path.is_file() else {}
    return {tuple(key.split("|")): value for key, value in saved.items()}


def record_speed(path: Path, task: str, space: str, speed: dict) -> None:
    """Add one throughput to the file, merged with what is on disk now (other processes write it too)."""
    from latent_gym.atomic_files import write_json

    speeds = read_speeds(path)
    speeds[(task, space)] = speed
    write_json(path, {"|".join(key): value for key, value in speeds.items()})  # a reader never sees half of it


# ------------------------------------------------------------------------------ report
def mean_curve(records: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Evaluation steps and success rate averaged over seeds (on the steps every seed evaluated)."""
    length = min(len(r["curve"]["steps"]) for r in records)
    steps = np.array(records[0]["curve"]["steps"][:length])
    rates = np.mean([np.array(r["curve"]["successes"][:length]) / r["curve"]["episodes"] for r in records], axis=0)
    return steps, rates


def final_success(records: list[dict]) -> tuple[float, tuple[float, float], list[float]]:
    """Mean final success over seeds, the 95% Wilson interval of the pooled final episodes, per-seed values."""
    from latent_gym.evaluation import wilson_interval

    successes = sum(r["curve"]["successes"][-1] for r in records)
    episodes = sum(r["curve"]["episodes"] for r in records)
    per_seed = [r["curve"]["successes"][-1] / r["curve"]["episodes"] for r in records]
    return float(np.mean(per_seed)), wilson_interval(successes, episodes), per_seed


def steps_to_reach(records: list[dict], target: float) -> int | None:
    """First evaluation step at which the seed-averaged success reaches ``target`` (None if never)."""
    steps, rates = mean_curve(records)
    hits = np.flatnonzero(rates >= target - 1e-9)
    return int(steps[hits[0]]) if len(hits) else None


def plot_task(task: str, by_space: dict[str, list[dict]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 3.6))
    for space, records in by_space.items():
        for record in records:
            curve = record["curve"]
            axis.plot(curve["steps"], np.array(curve["successes"]) / curve["episodes"], color=COLOURS[space], alpha=0.25, lw=0.8)
        steps, rates = mean_curve(records)
        axis.plot(steps, rates, color=COLOURS[space], lw=2, label=f"{space} ({len(records)} seed{'s' * (len(records) > 1)})")
    axis.set(
        xlabel="env steps", ylabel="eval success rate", ylim=(-0.03, 1.03), title=f"PPO on {task}: physical vs latent actions"
    )
    axis.legend(fontsize=8, loc="upper left")
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)


def task_note(task: str, by_space: dict[str, list[dict]]) -> str:
    """One bullet: the decoder's held-out error and, for latent-bc, the cloning and its success before PPO."""
    latent = by_space.get("latent") or by_space.get("latent-bc")
    parts = []
    if latent and latent[0].get("decoder"):
        report = decoder_report(Path(latent[0]["decoder"]))
        if report["val_mse"] is not None:
            per_dim = ", ".join(f"{v:.2f}" for v in report["val_mse_per_dim"] or [])
            parts.append(f"decoder held-out action MSE {report['val_mse']:.3f} (mean-action baseline "
                         f"{report['val_mean_action_mse']:.3f}; per action dimension {per_dim})")  # fmt: skip
    clones = [r for r in by_space.get("latent-bc", []) if r["bc"]]
    if clones:
        bc = clones[0]["bc"]
        start = np.mean([r["curve"]["successes"][0] / r["curve"]["episodes"] for r in clones])
        parts.append(f"latent-bc cloned {bc['pairs']} IDM-labelled expert states (expert success {bc['expert_success']:.0%}, "
                     f"train MSE {np.mean([r['bc']['train_mse'] for r in clones]):.3f}); success before PPO {start:.0%}")  # fmt: skip
    return f"- {task}: " + ("; ".join(parts) if parts else "physical only") + "."


PARTITION_FLAGS = ("--tasks", "--spaces", "--seeds", "--threads")
"""Flags that choose which runs a process trains, not how they are trained."""


def settings_flags(argv: list[str]) -> list[str]:
    """``argv`` without the partition flags (and their values): the settings the runs share."""
    kept, skipping = [], False
    for word in argv:
        if word.startswith("--"):
            skipping = word in PARTITION_FLAGS
        if not skipping:
            kept.append(word)
    return kept


def report(args, speeds: dict) -> None:
    lines = [
        f"# PPO in the latent vs the physical action space ({time.strftime('%Y-%m-%d')})",
        "",
        f"Command: `{' '.join(['python benchmarks/rl_latent_vs_physical.py', *settings_flags(args.argv)])}` (processes "
        "may split its runs with `--tasks`, `--spaces` and `--seeds`; the rows hold the runs recorded with its settings)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, torch threads {args.threads}, runs one at a time per process (processes with disjoint --spaces or --seeds may share the work). "
        f"{args.steps:,} env steps per run, deterministic evaluation on {args.eval_episodes} fixed seeds every "
        f"{args.eval_every:,} steps. Final success: mean over seeds; interval: 95% Wilson over the pooled final "
        "evaluation episodes. Steps to physical's final: first evaluation where the seed-averaged curve reaches "
        "the physical agent's final mean success.",
        "",
        f"PPO (`latent_gym.rl.PPOConfig`): {dataclasses.asdict(ppo_config(args))}. Latent spaces: "
        + (
            "the given --lam/--decoder."
            if args.lam
            else f"one pipeline per task ({args.pipeline_episodes} noisy fast-expert "
            f"episodes at {args.pipeline_image_size} px, LAPO + VAE d_z 32, {args.pipeline_steps} LAM steps, MLP decoder)."
        )
        + f" latent-bc's cloning (`latent_gym.rl.BCConfig`): {dataclasses.asdict(bc_config(args))}.",
        "",
        "| task | space | seeds | final success | 95% interval | per seed | steps to physical's final | "
        "train env steps/s | env-only steps/s | decoding share |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    figures, notes = [], []
    for spec in args.tasks:
        task, seeds = task_seeds(spec)
        by_space = {}
        for space in SPACES:  # every setting on disk: processes with disjoint --spaces share one report
            records = [
                json.loads(p.read_text())
                for seed in seeds
                if finished(p := record_path(args, task, space, seed), args, space, say=False)
            ]
            if records:
                by_space[space] = records
        if not by_space:
            continue
        target = final_success(by_space["physical"])[0] if "physical" in by_space else None
        for space, records in by_space.items():
            mean, (low, high), per_seed = final_success(records)
            reach = steps_to_reach(records, target) if target is not None and target > 0 else None
            sps = np.mean([r["train_steps_per_s"] for r in records])
            only = speeds.get((task, space)) or {}
            lines.append(
                f"| {task} | {space} | {len(records)} | {mean:.0%} | {low:.0%}-{high:.0%} | "
                f"{', '.join(f'{v:.0%}' for v in per_seed)} | {'-' if reach is None else f'{reach:,}'} | {sps:,.0f} | "
                f"{only.get('steps_per_s', 0):,.0f} | {100 * only.get('decode_share', 0):.0f}% |"
            )
        png = Path(args.results_dir) / f"{args.name}_{task}.png"
        plot_task(task, by_space, png)
        figures.append(f"![{task}]({png.name})")
        notes.append(task_note(task, by_space))
    lines += ["", *notes, "", *figures, ""]
    (Path(args.results_dir) / f"{args.name}.md").write_text("\n".join(lines))


def main(argv=None) -> None:
    import sys

    import torch

    args = parse_args(argv)
    args.argv = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--report-only"]  # the command that trained
    torch.set_num_threads(
        args.threads
    )  # before the pipeline: torch's default oversubscribes a shared CPU (7 vs 110 LAM samples/s)
    root = Path(args.work_dir)
    records_dir(args).mkdir(parents=True, exist_ok=True)
    speeds_path = records_dir(args) / "throughput.json"
    for spec in [] if args.report_only else args.tasks:
        task, seeds = task_seeds(spec)
        lam_dir = decoder_dir = None
        if any(space != "physical" for space in args.spaces):
            lam_dir, decoder_dir = latent_space(task, args, root)
        for space in args.spaces:
            if (task, space) not in read_speeds(speeds_path):
                speed = throughput(task, space, args, decoder_dir)
                record_speed(speeds_path, task, space, speed)
                print(f"[throughput] {task} {space}: {speed['steps_per_s']:,.0f} env steps/s, "
                      f"{100 * speed['decode_share']:.0f}% decoding", flush=True)  # fmt: skip
        for seed in seeds:
            if args.seeds is not None and seed not in args.seeds:
                continue
            for space in args.spaces:
                if finished(record_path(args, task, space, seed), args, space):
                    print(f"[skip] {task} {space} seed {seed}: done", flush=True)
                    continue
                train_run(task, space, seed, args, root, lam_dir, decoder_dir)
                report(args, read_speeds(speeds_path))
    report(args, read_speeds(speeds_path))
    print(f"wrote {Path(args.results_dir) / (args.name + '.md')}", flush=True)


if __name__ == "__main__":
    from latent_gym.stops import run_until_stopped

    raise SystemExit(run_until_stopped("rl_latent_vs_physical.py", main))
