"""Integration strategies benchmark: closed-loop success of policies trained with latent actions.

For each robot family (Franka: LiftCube + OpenDrawer, one multi-task policy conditioned on the
instruction; ALOHA: PressStapler), with a large action-free set (``--episodes`` per task) and a
small labelled one (``--demos`` per task), LAPO + VAE d_z=32:

1. collect (fast scripted experts, 64 px): the action-free videos, the same episodes with labels
   (for the upper bound) and the few demos, on disjoint seeds;
2. train the family's LAM on the videos, annotate them (Stage II labels);
3. per training seed: ``scratch`` on the demos, the five strategies (one Stage II model serves DAP
   and LAP, the JAP model serves JAP-DAP and JAP-LAP), and ``upper`` (scratch on every episode with
   its labels);
4. evaluate each policy on each task's fixed seeds (``--eval-episodes``) in vector envs.

Every stage resumes from what it saved (collections, checkpoints, eval_info.json), so a run that
stops is continued by running the same command again; the tables are rewritten after every cell.
Each evaluated cell's record (its settings, evaluations and training speed) is written beside the
tables, under ``--results-dir/<name>_cells/<family>/seed<k>/<strategy>.json``: the records are
committed, so the table is rebuilt and finished cells are skipped where the work dir is gone (a
later session, another machine); a record made with other settings is ignored.

    python benchmarks/integration_strategies.py                       # seed 0, both families
    python benchmarks/integration_strategies.py --seeds 0 1 2         # the three-seed table
    python benchmarks/integration_strategies.py --families franka --steps 300 --eval-episodes 4  # a quick look
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

from latent_gym.policies.strategies import STRATEGIES
from latent_gym.study import paper

RESULTS = Path(__file__).resolve().parent / "results"
STRATEGY_ORDER = (*STRATEGIES.names(), "upper", "scratch-noshift", "jap-noshift", "upper-noshift")
"""The strategies, then cells that are not strategies: ``upper`` (scratch on every episode, labelled)
and ``-noshift`` variants."""
DEFAULT_STRATEGIES = tuple(name for name in STRATEGY_ORDER if name != "jap-noshift")
"""What a run trains unless told; ``jap-noshift`` asks whether JAP's lead holds without the shift."""
NO_SHIFT_SUFFIX = "-noshift"
"""Cells trained without the random-shift augmentation (the paper's setting)."""
PAPER_RANKING = f"{paper.strategy_ranking()} (the paper's Fig. on action heads)"


@dataclass(frozen=True)
class Family:
    name: str
    tasks: tuple[tuple[str, int], ...]
    """(task name, first collection seed): seeds differ so episode folders of tasks never collide."""
    chunk_size: int
    action_steps: int
    execution: str = "ensemble"
    """How chunks run in evaluation: temporal ensembling measured best on LiftCube's upper bound
    (78% vs 66-68% open-loop over 4-8 steps and 34% re-planning every step, 50 episodes each)."""


FAMILIES = {
    "franka": Family("franka", (("FrankaLiftCube", 0), ("FrankaOpenDrawer", 100_000)), chunk_size=8, action_steps=4),
    "aloha": Family("aloha", (("AlohaPressStapler", 0),), chunk_size=16, action_steps=8),
}
DEMO_SEED_OFFSET = 10_000
DEFAULT_NAME = "integration_strategies"


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work-dir", default="runs/bench_is", help="collections, models and evaluations (reused)")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="training seeds")
    parser.add_argument("--strategies", nargs="+", default=list(DEFAULT_STRATEGIES), choices=list(STRATEGY_ORDER))
    parser.add_argument("--episodes", type=int, default=200, help="action-free episodes per task")
    parser.add_argument("--demos", type=int, default=10, help="labelled demos per task")
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--lam-steps", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=3000, help="steps of every final stage")
    parser.add_argument("--pretrain-steps", type=int, default=3000, help="steps of Stage II and of the JAP model")
    parser.add_argument("--random-shift", type=int, default=4, help="augmentation in pixels (0: off, as in the paper)")
    parser.add_argument(
        "--proprio",
        action="store_true",
        help="policies read the proprioceptive state beside the front view (the paper: view only)",
    )
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--num-envs", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--name", default=DEFAULT_NAME, help="result file stem under --results-dir (another name trains its own policies)"
    )
    parser.add_argument("--results-dir", type=Path, default=RESULTS, help="tables, plot and cell records")
    parser.add_argument("--report-only", action="store_true", help="rewrite the tables from the cell records; train nothing")
    return parser.parse_args(argv)


# ---------------------------------------------------------------------------------- data
def collect(env: str, out: Path, episodes: int, seed: int, strip: bool, image_size: int) -> None:
    """Record one set; the state vectors are kept too, so a ``--proprio`` table shares the data."""
    from latent_gym.data import CollectConfig
    from latent_gym.data import collect as run_collect
    from latent_gym.data.sharding import read_collection

    config = CollectConfig(
        env_id=f"latent_gym/{env}-v0", out=str(out), episodes=episodes, seed=seed, expert_style="fast",
        image_size=image_size, strip_actions=strip, record_state=True, resume=read_collection(out) is not None,
        show_progress=False,
    )  # fmt: skip
    result = run_collect(config)
    print(f"  {out}: {result.total} episodes ({result.recorded} new)", flush=True)


def combine(recordings: list[Path], out: Path) -> Path:
    """One recording of several tasks' episodes: ``out/episodes/`` links to theirs."""
    from latent_gym.data.minari_io import EPISODES_DIR, recorded_episode_dirs

    target = out / EPISODES_DIR
    target.mkdir(parents=True, exist_ok=True)
    for recording in recordings:
        for episode in recorded_episode_dirs(recording):
            link = target / episode.name
            if not link.exists():
                link.symlink_to(episode.resolve(), target_is_directory=True)
    return out


def prepare_family(family: Family, args, root: Path) -> dict[str, Path]:
    data = root / "data"
    sets = {"videos": [], "all": [], "demos": []}
    for env, seed in family.tasks:
        print(f"[collect] {env}", flush=True)
        collect(env, data / env / "videos", args.episodes, seed, True, args.image_size)
        collect(env, data / env / "all", args.episodes, seed, False, args.image_size)
        collect(env, data / env / "demos", args.demos, seed + DEMO_SEED_OFFSET, False, args.image_size)
        for kind in sets:
            sets[kind].append(data / env / kind)
    paths = {kind: combine(recordings, root / family.name / kind) for kind, recordings in sets.items()}
    paths["lam"] = train_lam(paths["videos"], root / family.name / "lam", args)
    paths["annotated"] = annotate(paths["lam"], paths["videos"], root / family.name / "annotated")
    return paths


def train_lam(videos: Path, out: Path, args) -> Path:
    from latent_gym.lam import LAMConfig
    from latent_gym.training import TrainConfig, train

    print(f"[train-lam] {out}", flush=True)
    lam = LAMConfig(paradigm="lapo", regularizer="vae", latent_dim=32, image_size=args.image_size)
    config = TrainConfig(
        data=str(videos), out=str(out), steps=args.lam_steps, batch_size=64, resume=(out / "trainer_state.json").is_file(),
        num_threads=args.threads, progress=False, val_every=max(args.lam_steps // 4, 1),
    )  # fmt: skip
    train(config, lam)
    return out


def annotate(lam: Path, videos: Path, out: Path) -> Path:
    from latent_gym.data.annotation import AnnotateConfig
    from latent_gym.data.annotation import annotate as run_annotate

    print(f"[annotate] {out}", flush=True)
    run_annotate(
        AnnotateConfig(
            lam=str(lam), data=str(videos), out=str(out), resume=(out / "annotation.json").is_file(), show_progress=False
        )
    )
    return out


# -------------------------------------------------------------------------------- policies
def train_strategy(name: str, family: Family, paths: dict[str, Path], seed: int, args, root: Path) -> Path:
    from latent_gym.policies import PolicyConfig, StageConfig, TrainPolicyConfig, train_policy
    from latent_gym.policies.strategy_training import PRETRAIN_DIR

    runs = policies_dir(family, seed, args, root)
    out, cell = runs / name, name
    shift = 0 if name.endswith(NO_SHIFT_SUFFIX) else args.random_shift
    name = name.removesuffix(NO_SHIFT_SUFFIX)
    stage = StageConfig(steps=args.steps, seed=seed, random_shift=shift, num_threads=args.threads, show_progress=False)
    pretrain = StageConfig(
        steps=args.pretrain_steps, seed=seed, random_shift=args.random_shift, num_threads=args.threads, show_progress=False
    )
    policy = PolicyConfig(
        chunk_size=family.chunk_size, action_steps=family.action_steps, execution=family.execution, image_size=args.image_size
    )
    strategy, demos, pretrained = name, paths["demos"], None
    if name == "upper":
        strategy, demos = "scratch", paths["all"]
    source = STRATEGIES[strategy].pretraining
    if source is not None and source.trained_by != strategy:  # another strategy's run trains it: share that one
        trained = train_strategy(source.trained_by, family, paths, seed, args, root)
        pretrained = trained / PRETRAIN_DIR if source.alone else trained
    uses_videos = STRATEGIES[strategy].uses_latents
    config = TrainPolicyConfig(
        strategy=strategy, demos=str(demos), out=str(out), videos=str(paths["annotated"]) if uses_videos else None,
        lam=str(paths["lam"]) if uses_videos else None, pretrained=None if pretrained is None else str(pretrained),
        policy=policy, stage=stage, pretrain=pretrain, proprio=args.proprio,
    )  # fmt: skip
    if not _finished(out):
        print(f"[train] {family.name} seed {seed} {cell}", flush=True)
    train_policy(config)  # a stop signal raises latent_gym.stops.Stopped: the cell is not recorded
    return out


def policies_dir(family: Family, seed: int, args, root: Path) -> Path:
    """A seed's policies, beside the family's LAM; a table of another ``--name`` (other final-stage
    steps, say) trains its own, so it neither resumes nor overwrites these."""
    base = root / family.name if args.name == DEFAULT_NAME else root / family.name / args.name
    return base / f"seed{seed}"


def _finished(out: Path) -> bool:
    state = out / "trainer_state.json"
    if not state.is_file():
        return False
    saved = json.loads(state.read_text())
    return saved.get("step") == saved.get("steps")


def evaluate_policy(policy_dir: Path, family: Family, args) -> dict[str, dict]:
    from latent_gym.evaluation import evaluate
    from latent_gym.policies import load_policy

    results = {}
    policy = None
    for env, _ in family.tasks:
        out = policy_dir / "eval" / env
        info_path = out / "eval_info.json"
        if not info_path.is_file():
            if policy is None:
                policy = load_policy(policy_dir)
                policy.set_execution(family.execution, family.action_steps)
            print(f"[eval] {policy_dir.relative_to(policy_dir.parents[2])} on {env}", flush=True)
            evaluate(
                policy, f"latent_gym/{env}-v0", episodes=args.eval_episodes, num_envs=args.num_envs, out=out,
                video_episodes=2, show_progress=False,
            )  # fmt: skip
        results[env] = json.loads(info_path.read_text())
    return results


def bare_env_steps_per_s(env: str, args, steps: int = 400) -> float:
    """Random actions in the same vector env the evaluation uses (pixels at the policy's size)."""
    import gymnasium as gym
    import numpy as np

    from latent_gym.envs.rendering import fork_safe_vector_kwargs

    envs = gym.make_vec(
        f"latent_gym/{env}-v0", num_envs=args.num_envs, vectorization_mode="async", vector_kwargs=fork_safe_vector_kwargs(None),
        obs_type="pixels", image_size=args.image_size,
    )  # fmt: skip
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps // args.num_envs):
        envs.step(
            rng.uniform(envs.single_action_space.low, envs.single_action_space.high, envs.action_space.shape).astype(np.float32)
        )
    rate = steps / (time.perf_counter() - start)
    envs.close()
    return rate


# ---------------------------------------------------------------------------------- report
def report(cells: dict, speeds: dict, args) -> None:
    """Markdown + JSON of success per family, task and strategy (pooled over seeds), plus a PNG."""
    from latent_gym.evaluation.results import wilson_interval
    from latent_gym.policies import PolicyConfig

    rows, table = [], {}
    for (family, seed, strategy), per_task in sorted(cells.items()):
        for env, info in per_task["eval"].items():
            key = (family, env, strategy)
            entry = table.setdefault(key, {"successes": 0, "n": 0, "seeds": [], "samples_per_s": [], "env_steps_per_s": []})
            episodes = info["per_episode"]
            entry["successes"] += sum(bool(e["success"]) for e in episodes)
            entry["n"] += len(episodes)
            entry["seeds"].append(seed)
            entry["samples_per_s"].append(per_task["samples_per_s"])
            steps_per_s = info["aggregated"].get("env_steps_per_s")
            if steps_per_s:
                entry["env_steps_per_s"].append(steps_per_s)
    lines = [
        "# Integration strategies: closed-loop success",
        "",
        f"{table_commands(args, cells)} "
        f"({args.episodes} action-free episodes and {args.demos} labelled demos per task, fast scripted experts, "
        f"{args.image_size} px front view{' and the proprioceptive state' if args.proprio else ''}; LAPO + VAE d_z=32 LAM ({args.lam_steps} steps); Stage II / JAP "
        f"{args.pretrain_steps} steps, final stages {args.steps} steps, batch 64, random shift {args.random_shift} px; "
        f"{args.eval_episodes} evaluation episodes per task and seed from seed 1,000,000). `upper` is scratch trained on "
        "every episode with its labels.",
        "",
        f"Stand-ins: the policy is a small {PolicyConfig().backbone} (width {PolicyConfig().width}) trained from scratch, not the paper's pretrained Qwen3-VL-4B VLM; the LAM is a small conv LAPO, not the paper's 700M transformer. Augmentation: a {args.random_shift} px random shift on every stage except the final stage of `-noshift` rows (0 px, the paper's setting: it uses no augmentation).",  # fmt: skip
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, no GPU. Success pooled over the seeds listed, "
        "with a 95% Wilson interval.",
        "",
        "| family | task | strategy | success | 95% interval | episodes | seeds | train samples/s | eval env-steps/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = {name: i for i, name in enumerate(STRATEGY_ORDER)}
    for (family, env, strategy), entry in sorted(table.items(), key=lambda kv: (kv[0][0], kv[0][1], order[kv[0][2]])):
        low, high = wilson_interval(entry["successes"], entry["n"])
        rate = entry["successes"] / max(entry["n"], 1)
        samples = sum(entry["samples_per_s"]) / len(entry["samples_per_s"])
        steps = sum(entry["env_steps_per_s"]) / len(entry["env_steps_per_s"]) if entry["env_steps_per_s"] else float("nan")
        lines.append(
            f"| {family} | {env} | {strategy} | {rate:.0%} | {low:.0%}-{high:.0%} | {entry['n']} | "
            f"{','.join(map(str, sorted(set(entry['seeds']))))} | {samples:.0f} | {steps:.0f} |"
        )
        rows.append({"family": family, "task": env, "strategy": strategy, "success": rate, "ci95": [low, high], **entry})
    if speeds:
        lines += ["", "Bare vector env (random actions, same sub-env count and image size): "
                  + ", ".join(f"{env} {rate:.0f} env-steps/s" for env, rate in speeds.items()) + "."]  # fmt: skip
    lines += ["", f"The paper's ranking: {PAPER_RANKING}.", ""]
    from latent_gym.atomic_files import write_text

    results = args.results_dir
    write_text(results / f"{args.name}.md", "\n".join(lines))
    arguments = {name: value for name, value in vars(args).items() if name != "results_dir"}  # no machine's path
    document = {"rows": rows, "bare_env_steps_per_s": speeds, "args": arguments}
    write_text(results / f"{args.name}.json", json.dumps(document, indent=1, default=str) + "\n")
    plot(rows, results / f"{args.name}.png")
    print("\n".join(lines), flush=True)


def table_commands(args, cells: dict) -> str:
    """The commands that train every cell in ``cells``, one per family (its seeds, and the settings
    that differ from the defaults), whichever invocations made them."""
    defaults = vars(parse_args([]))
    settings = [flag(name, getattr(args, name)) for name in SETTINGS if getattr(args, name) != defaults[name]]
    if args.name != DEFAULT_NAME:
        settings.insert(0, f"--name {args.name}")
    commands = []
    for family in sorted({family for family, _, _ in cells}):
        seeds = " ".join(map(str, sorted({seed for name, seed, _ in cells if name == family})))
        strategies = {strategy for name, _, strategy in cells if name == family}
        subset = (
            ""
            if strategies == set(DEFAULT_STRATEGIES)
            else f" --strategies {' '.join(sorted(strategies, key=STRATEGY_ORDER.index))}"
        )
        commands.append(
            f"`python benchmarks/integration_strategies.py --families {family} --seeds {seeds}{subset} {' '.join(settings)}`"
        )
    return " and ".join(commands) or "`python benchmarks/integration_strategies.py`"


def flag(name: str, value) -> str:
    """The command-line form of one setting (a switch is named alone)."""
    option = f"--{name.replace('_', '-')}"
    return option if value is True else f"{option} {value}"


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    tasks = sorted({row["task"] for row in rows})
    if not tasks:
        return
    figure, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    for axis, task in zip(axes[0], tasks):
        mine = sorted((row for row in rows if row["task"] == task), key=lambda row: STRATEGY_ORDER.index(row["strategy"]))
        names = [row["strategy"] for row in mine]
        values = [row["success"] for row in mine]
        errors = [[v - row["ci95"][0] for v, row in zip(values, mine)], [row["ci95"][1] - v for v, row in zip(values, mine)]]
        axis.bar(names, values, yerr=errors, capsize=3, color="#4c72b0")
        axis.set_ylim(0, 1)
        axis.set_title(task, fontsize=10)
        axis.tick_params(axis="x", rotation=45)
        axis.set_ylabel("success")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


SETTINGS = ("episodes", "demos", "image_size", "lam_steps", "steps", "pretrain_steps", "random_shift", "eval_episodes", "proprio")
"""The arguments a cell's result depends on: a record made with others is not this table's."""


def cell_settings(args) -> dict:
    return {name: getattr(args, name) for name in SETTINGS}


def cells_dir(args) -> Path:
    return args.results_dir / f"{args.name}_cells"


def cell_path(args, family: str, seed: int, strategy: str) -> Path:
    return cells_dir(args) / family / f"seed{seed}" / f"{strategy}.json"


def record_cell(args, family: Family, seed: int, strategy: str, policy_dir: Path, evals: dict[str, dict]) -> None:
    """Write one evaluated cell's record (atomically: a stopped run leaves none or all of it)."""
    from latent_gym.atomic_files import write_json

    extra = json.loads((policy_dir / "config.json").read_text())["extra"]
    record = {
        "settings": cell_settings(args), "eval": evals,
        "samples_per_s": extra.get("training", {}).get("samples_per_s", float("nan")),
    }  # fmt: skip
    write_json(cell_path(args, family.name, seed, strategy), record)


def recorded_cells(args) -> dict:
    """Every cell recorded with these settings, whichever invocation made it (the report of a run
    over one family or some seeds still shows the rest)."""
    settings = cell_settings(args)
    defaults = cell_settings(parse_args([]))  # a setting added later: older records were made with its default
    cells = {}
    for name in FAMILIES:
        for seed_dir in sorted((cells_dir(args) / name).glob("seed*")):
            seed = int(seed_dir.name.removeprefix("seed"))
            for strategy in STRATEGY_ORDER:
                path = seed_dir / f"{strategy}.json"
                record = json.loads(path.read_text()) if path.is_file() else None
                if record is not None and {**defaults, **record["settings"]} == settings:
                    cells[(name, seed, strategy)] = record
    return cells


def bare_speeds(args, family: Family | None = None) -> dict[str, float]:
    """Bare vector env steps/s per task, kept beside the cell records; with ``family``, its tasks
    not measured yet are measured first."""
    from latent_gym.atomic_files import write_json

    path = cells_dir(args) / "bare_env_steps_per_s.json"
    speeds = json.loads(path.read_text()) if path.is_file() else {}
    missing = [env for env, _ in family.tasks if env not in speeds] if family is not None else []
    for env in missing:
        speeds[env] = bare_env_steps_per_s(env, args)
    if missing:
        write_json(path, speeds)
    return speeds


def main(argv=None) -> None:
    args = parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(args.threads)
    root = Path(args.work_dir)
    if args.report_only:
        report(recorded_cells(args), bare_speeds(args), args)
        return
    for name in args.families:  # one family at a time: its table fills before the next one starts
        family = FAMILIES[name]
        # upper first: it says early whether the policy stack is competent at all.
        strategies = sorted(args.strategies, key=lambda cell: cell != "upper")
        recorded = recorded_cells(args)
        todo = [(seed, cell) for seed in args.seeds for cell in strategies if (name, seed, cell) not in recorded]
        print(f"[{name}] {len(todo)} cells to train, {len(args.seeds) * len(strategies) - len(todo)} recorded", flush=True)
        paths = prepare_family(family, args, root) if todo else None
        for seed, strategy in todo:
            out = train_strategy(strategy, family, paths, seed, args, root)
            record_cell(args, family, seed, strategy, out, evaluate_policy(out, family, args))
            report(recorded_cells(args), bare_speeds(args), args)
        report(recorded_cells(args), bare_speeds(args, family), args)


if __name__ == "__main__":
    from latent_gym.stops import run_until_stopped

    raise SystemExit(run_until_stopped("integration_strategies.py", main))
