"""PPO in a LAM's latent action space against the physical one, at equal env-step budgets.

Per task (state observations, ``latent_gym.rl.PPOConfig``'s hyper-parameters, VecNormalize),
settings that differ only in ``--spaces``:

- ``physical``: PPO from scratch on the task's 7-D end-effector actions;
- ``latent``: PPO from scratch on the unit box of the latent space, decoded by a frozen decoder;
- ``latent-bc``: the same latent space, the actor first behaviour-cloned on IDM-labelled expert
  states (``latent_gym.rl.bc``), then fine-tuned by PPO (LAPO's Stage 3, decoder frozen);
- ``latent-bc-online`` (not run by default): the same start with the decoder trained online, as
  part of the actor (``latent_gym.rl.policies.DecodedActorPolicy``).

``--variants NAME=SPACE:FIELD=VALUE,...`` adds settings of one of those spaces with other
``PPOConfig`` fields (the PCA box, ``latent_box=pca``; a held latent, ``hold_steps=4``; a smaller
initial std, ``log_std_init=-2``), each a ``--spaces`` choice, a row of the table and a records folder
of its own, so the runs of the spaces themselves keep their settings and records.

The benchmark is a plan of cached stages (``latent_gym.study``) under ``--work-dir/stages/``: per
task the demo's pipeline (``latent_gym.pipeline.add_pipeline``: collect, lam, decoder; sized by
``--pipeline.*``) unless ``--lam``/``--decoder`` are given, the cloning's labelled expert states
(``bc_demos``), one env-only throughput timing per space (``rl_throughput``) and one ``ppo`` stage per
task, space and seed. ``--workers N`` runs stages in a process pool, ``--backend ray`` as Ray
tasks. A stage's key is the hash of its config and inputs: a rerun reuses the finished stages, and
a stopped PPO run continues from its last evaluation (the agent is saved after each).

Each finished run is exported as a small JSON record (:data:`RECORD_SCHEMA`) to
``--results-dir/<name>_runs/<task>/<space>/seed<k>.json`` and the timings to ``throughput.json``
there. Those are committed with the table, so a later session or another machine (where ``runs/``
is gone) rebuilds the table from them (``--report-only``) and plans no stage for a run already
recorded with the same settings. After every run the learning-curve PNG per task and the Markdown
table ``--results-dir/<name>.md`` are rewritten.

    python benchmarks/rl_latent_vs_physical.py                    # LiftCube x 3 seeds, OpenDrawer x 1
    python benchmarks/rl_latent_vs_physical.py --tasks FrankaLiftCube:1 --steps 20000 --eval-every 10000 \\
        --eval-episodes 4 --pipeline.episodes 4 --pipeline.steps 20 --bc.episodes 3 --name quick --work-dir runs/quick
    python benchmarks/rl_latent_vs_physical.py --report-only      # the table from the committed records
    python benchmarks/rl_latent_vs_physical.py --variants latent-pca=latent:latent_box=pca,log_std_init=-2 \
        --spaces physical latent latent-pca                       # a variant beside the recorded runs
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro

from latent_gym.config_checks import check_choice, check_int
from latent_gym.pipeline import PipelineConfig
from latent_gym.rl.bc import BCConfig
from latent_gym.rl.ppo import SPACES, PPOConfig, config_settings
from latent_gym.study.plan import StageGraph

RESULTS = Path(__file__).resolve().parent / "results"
COLOURS = {"physical": "tab:blue", "latent": "tab:orange", "latent-bc": "tab:green", "latent-bc-online": "tab:red"}
VARIANT_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")

BENCHMARK_BC = BCConfig(episodes=600, log_std=-3.0, critic_warmup=50_000)
"""latent-bc's cloning here, where ``BCConfig``'s defaults differ: on LiftCube 50 fast-expert
episodes (~900 states) clone to 0/30, 600 to 8/30; the clone acting with log std -1 over 32 latent
dimensions solves 0/30, with -3 7/30 (stochastic, 30 fixed seeds)."""
BENCHMARK_PIPELINE = PipelineConfig(episodes=60, steps=1500, score=False, progress=False)
"""Each task's LAM and decoder: the demo's pipeline on more episodes and steps, unscored."""
PIPELINE_OWNED = ("env", "seed", "score", "score_episodes", "progress")
"""PipelineConfig fields the benchmark sets itself (the task, seed 0, unscored, its own progress lines)."""
FLAGS = {PipelineConfig: {name: tyro.conf.Suppress for name in PIPELINE_OWNED}}

RECORD_SCHEMA = {
    "task, space, seed": "the run (latent_gym/<task>-v0)",
    "settings": "what the run was trained with: steps, eval_every, eval_episodes, ppo (PPOConfig), bc "
    "(BCConfig, cloning spaces), latent_space ({'pipeline': PipelineConfig fields} or {'lam', 'decoder': "
    "{'path', 'weights_sha256'}}, latent spaces); a table shows only records whose settings match its command",
    "curve": "LearningCurve.as_dict(): steps, successes, episodes, train_seconds, eval_seconds",
    "bc": "what the cloning measured: pairs, expert_success, train_mse, seconds ({} without cloning)",
    "train_steps_per_s, wall_seconds": "training env steps per second; the run's seconds, attempts summed",
    "ppo": "dataclasses.asdict(PPOConfig) of the run",
    "lam, decoder": "where the run's LAM and decoder were (None for physical)",
    "decoder_report": "val_mse, val_mse_per_dim, val_mean_action_mse, train_mse of the decoder (None for physical)",
    "finished": "YYYY-MM-DD the run was exported",
    "machine": "cpu, torch_threads, parallel_runs (1, N with --workers N, or 'ray')",
    "stage": "the key of its ppo stage under --work-dir/stages/ppo/",
}
"""The committed record of one run (``<name>_runs/<task>/<space>/seed<k>.json``). Records written
before a field existed are read as they were trained (:func:`matches`)."""
LATENT_SPACE_BEFORE = {"pipeline": {"episodes": 60, "noise": 0.1, "expert_style": "fast", "image_size": 64, "steps": 1500,
                                    "batch_size": 32, "latent_dim": 32, "regularizer": "vae", "width": None,
                                    "decoder_steps": 1000, "decoder_hidden_sizes": [256, 256]}}  # fmt: skip
"""The latent space of the records written before it was part of their settings (the pipeline
defaults of then, which their table's header names)."""


@dataclass
class Args:
    """PPO in the physical, a latent and a behaviour-cloned latent action space, one plan of cached stages."""

    tasks: tuple[str, ...] = ("FrankaLiftCube:3", "FrankaOpenDrawer:1")
    """TASK[:SEEDS] (latent_gym/TASK-v0; seeds 0..SEEDS-1, default 1)."""
    spaces: tuple[str, ...] = SPACES[:3]
    """Settings to train (latent-bc-online: the decoder trained with the policy; or the name of a --variants entry)."""
    variants: tuple[str, ...] = ()
    """NAME=SPACE:FIELD=VALUE[,FIELD=VALUE...]: SPACE trained with those ``PPOConfig`` fields instead of
    --ppo's, under the name NAME (its row, records folder and --spaces choice); e.g.
    ``latent-pca=latent:latent_box=pca,log_std_init=-2`` or ``latent-bc-hold=latent-bc:hold_steps=4``."""
    seeds: tuple[int, ...] | None = None
    """Train only these seeds of each task (parallel processes may split the seeds)."""
    steps: int = 1_000_000
    """Env steps of every run."""
    eval_every: int = 100_000
    """Env steps between evaluations."""
    eval_episodes: int = 30
    """Fixed-seed episodes per evaluation."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyper-parameters and the training envs' shape (``--ppo.n-steps``, ``--ppo.target-kl``, ...)."""
    bc: BCConfig = field(default_factory=lambda: BENCHMARK_BC)
    """latent-bc's cloning (``--bc.episodes``, ``--bc.log-std``, ...)."""
    pipeline: PipelineConfig = field(default_factory=lambda: BENCHMARK_PIPELINE)
    """Each task's LAM and decoder, unless --lam/--decoder (``--pipeline.episodes``, ``--pipeline.steps``, ...)."""
    lam: str | None = None
    """LAM checkpoint for every task (with --decoder; default: one pipeline per task)."""
    decoder: str | None = None
    """Decoder checkpoint for every task (with --lam)."""
    throughput_steps: int = 4000
    """Env steps of each random-action throughput timing."""
    work_dir: str = "runs/rl_latent_vs_physical"
    """The stages (pipelines, cloning data, agent checkpoints), reused by a rerun."""
    workers: int = 1
    """Stages run at once by the local backend (timings are taken beside the other stages then)."""
    backend: str = "local"
    """'local' (this process, or --workers processes) or 'ray'."""
    address: str | None = None
    """Ray cluster address (--backend ray; default: a running instance or a new local one)."""
    threads: int = 1
    """torch threads of each stage."""
    name: str = "rl_latent_vs_physical"
    """Result file stem under --results-dir."""
    results_dir: str = str(RESULTS)
    """Where the table, the PNGs and the records go."""
    report_only: bool = False
    """Rewrite the table and PNGs from the records in --results-dir; train nothing."""

    def __post_init__(self) -> None:
        from latent_gym.study.backends import check_backend

        for spec in self.tasks:
            name, _, count = spec.partition(":")
            if not name or (count and not count.isdigit()) or count == "0":
                raise ValueError(f"tasks must be TASK or TASK:SEEDS with SEEDS >= 1, got {spec!r}")
        variants = parse_variants(self.variants, self.ppo)  # raises on a bad entry
        for space in self.spaces:
            check_choice("spaces", space, [*SPACES, *variants])
        for name in ("steps", "eval_every", "eval_episodes", "throughput_steps", "threads"):
            check_int(name, getattr(self, name))
        if (self.lam is None) != (self.decoder is None):
            raise ValueError(f"--lam and --decoder go together, got lam={self.lam!r} and decoder={self.decoder!r}")
        check_backend(self.backend, self.workers, self.address, self.threads)


def task_seeds(spec: str) -> tuple[str, list[int]]:
    name, _, count = spec.partition(":")
    return name, list(range(int(count or 1)))


def task_id(task: str) -> str:
    return f"latent_gym/{task}-v0"


@dataclass(frozen=True)
class Variant:
    """A ``--variants`` entry: a space trained with other PPO settings under a name of its own."""

    space: str
    """The space it trains (one of ``SPACES``)."""
    overrides: dict
    """The ``PPOConfig`` fields it sets, parsed to their types."""
    ppo: PPOConfig
    """--ppo with ``overrides``."""


def parse_variants(entries: tuple[str, ...], ppo: PPOConfig) -> dict[str, Variant]:
    """NAME -> :class:`Variant` of ``--variants`` entries ``NAME=SPACE:FIELD=VALUE,...`` (errors quote the entry)."""
    fields = {field.name: field for field in dataclasses.fields(PPOConfig)}
    variants: dict[str, Variant] = {}
    for entry in entries:
        name, _, rest = entry.partition("=")
        space, _, assignments = rest.partition(":")
        if not name or name in SPACES or name in variants or space not in SPACES or not assignments:
            raise ValueError(
                f"variants must be NAME=SPACE:FIELD=VALUE[,FIELD=VALUE...] with a new NAME (not one of {list(SPACES)}) "
                f"and SPACE one of {list(SPACES)}, got {entry!r}"
            )
        overrides = {}
        for assignment in assignments.split(","):
            field, _, text = assignment.partition("=")
            if field not in fields or not text:
                raise ValueError(f"variants: {entry!r} sets {field!r}, which is not a PPOConfig field (or has no value)")
            overrides[field] = parse_value(getattr(ppo, field), text, entry)
        variants[name] = Variant(space, overrides, dataclasses.replace(ppo, **overrides))
    return variants


def parse_value(current, text: str, entry: str):
    """``text`` as a value of the type of a field's ``current`` value (a bool, number, string or tuple of ints)."""
    try:
        if isinstance(current, bool):
            if text.lower() not in ("true", "false"):
                raise ValueError(text)
            return text.lower() == "true"
        if isinstance(current, tuple):
            return tuple(int(width) for width in text.split("x"))  # net_arch=256x256
        if isinstance(current, (int, float)) and not isinstance(current, bool):
            return type(current)(float(text)) if isinstance(current, float) else int(text)
        return None if text == "None" else text
    except ValueError:
        raise ValueError(f"variants: {entry!r} gives {text!r} where a {type(current).__name__} belongs") from None


def space_of(args: Args, name: str) -> str:
    """The space a setting trains: itself, or a variant's space."""
    variant = parse_variants(args.variants, args.ppo).get(name)
    return name if variant is None else variant.space


def ppo_of(args: Args, name: str) -> PPOConfig:
    """The PPO settings of a setting: --ppo, or a variant's."""
    variant = parse_variants(args.variants, args.ppo).get(name)
    return args.ppo if variant is None else variant.ppo


def needs_demos(args: Args, name: str) -> bool:
    """Whether a setting's ppo stage reads the labelled expert states: to clone them, or to fit its PCA box to them."""
    space = space_of(args, name)
    return space.startswith("latent-bc") or (space in ("latent", "latent-bc") and ppo_of(args, name).latent_box == "pca")


# ------------------------------------------------------------------------------ settings
def latent_space_settings(args: Args) -> dict:
    """What the latent spaces are made from: the pipeline's settings, or the given checkpoints."""
    if args.lam is not None:
        from latent_gym.study.pipeline_stages import given_checkpoint

        return {"lam": given_checkpoint(args.lam), "decoder": given_checkpoint(args.decoder)}
    pipeline = dataclasses.asdict(args.pipeline)
    return {"pipeline": {key: value for key, value in pipeline.items() if key not in PIPELINE_OWNED}}


def run_settings(args: Args, name: str) -> dict:
    """What a run of setting ``name`` (a space or a variant) is trained with (the cloning for the
    cloning spaces, the latent space for the latent ones), as JSON."""
    space = space_of(args, name)
    settings = {"steps": args.steps, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
                "ppo": config_settings(ppo_of(args, name))}  # fmt: skip
    if name != space:  # a variant: which space it trains is part of its settings
        settings["space"] = space
    if space.startswith("latent-bc"):
        settings["bc"] = dataclasses.asdict(args.bc)
    if space != "physical":
        settings["latent_space"] = latent_space_settings(args)
    return json.loads(json.dumps(settings))


def matches(record: dict, settings: dict, space: str) -> bool:
    """Whether a record of a run in ``space`` was trained with ``settings``, reading the fields
    added since it was written as the run behaved (one with other settings is trained again)."""
    from latent_gym.rl import bc
    from latent_gym.rl.ppo import fill_fields_added

    saved = dict(record.get("settings") or {})
    if isinstance(saved.get("ppo"), dict):
        # filled, then without the optional fields at their old values, as run_settings writes them
        saved["ppo"] = json.loads(json.dumps(config_settings(PPOConfig.from_dict(fill_fields_added(saved["ppo"])))))
    episodes = saved.pop("bc_episodes", None)  # written before --bc: BCConfig's defaults but for the episodes
    if episodes is not None and space.startswith("latent-bc"):
        saved["bc"] = {**dataclasses.asdict(bc.BCConfig()), **bc.FIELDS_ADDED, "episodes": episodes}
    elif isinstance(saved.get("bc"), dict):
        saved["bc"] = fill_fields_added(saved["bc"], bc.FIELDS_ADDED)
    if space != "physical":
        saved.setdefault("latent_space", LATENT_SPACE_BEFORE)
    return saved == settings


def records_dir(args: Args) -> Path:
    """Where the finished runs' records and the throughput timings live (beside the table, committed)."""
    return Path(args.results_dir) / f"{args.name}_runs"


def record_path(args: Args, task: str, space: str, seed: int) -> Path:
    return records_dir(args) / task / space / f"seed{seed}.json"


def read_record(args: Args, task: str, space: str, seed: int) -> dict | None:
    """The committed record of a run, if it was trained with this command's settings."""
    path = record_path(args, task, space, seed)
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    return record if matches(record, run_settings(args, space), space_of(args, space)) else None


def speeds_path(args: Args) -> Path:
    return records_dir(args) / "throughput.json"


def read_speeds(args: Args) -> dict[tuple[str, str], dict]:
    """Throughput per (task, space) as exported so far, by this or any process sharing the records."""
    path = speeds_path(args)
    saved = json.loads(path.read_text()) if path.is_file() else {}
    return {tuple(key.split("|")): value for key, value in saved.items()}


# ------------------------------------------------------------------------------ the plan
@dataclass
class BenchmarkPlan:
    """The stages of the runs not recorded yet, and which stage gives which figure."""

    graph: StageGraph
    runs: dict[tuple[str, str, int], str] = field(default_factory=dict)
    """(task, space, seed) -> its ppo stage."""
    speeds: dict[tuple[str, str], str] = field(default_factory=dict)
    """(task, space) -> its rl_throughput stage."""
    decoders: dict[str, str] = field(default_factory=dict)
    """task -> its decoder stage (a pipeline's)."""


def build_plan(args: Args, log=print) -> BenchmarkPlan:
    """Stages for every run of ``args`` without a matching record, and their dependencies."""
    from latent_gym.pipeline import add_pipeline
    from latent_gym.rl.bc import DEMO_FIELDS

    plan = BenchmarkPlan(StageGraph())
    graph, speeds = plan.graph, read_speeds(args)
    ppo = config_settings(args.ppo)
    for spec in args.tasks:
        task, seeds = task_seeds(spec)
        runs = []
        for seed in seeds:
            for space in args.spaces if args.seeds is None or seed in args.seeds else ():
                if read_record(args, task, space, seed) is not None:
                    log(f"[skip] {task} {space} seed {seed}: recorded in {record_path(args, task, space, seed)}")
                else:
                    runs.append((space, seed))
        timed = [space for space in args.spaces if (task, space) not in speeds]
        lam_inputs, decoder_inputs, given = {}, {}, {}  # the task pipeline's stages, or the given checkpoints
        if any(space_of(args, space) != "physical" for space in [*timed, *(space for space, _ in runs)]):
            if args.lam is None:
                pipeline = add_pipeline(graph, dataclasses.replace(args.pipeline, env=task_id(task), seed=0, score=False))
                lam_inputs, decoder_inputs = {"lam": pipeline.lam}, {"decoder": pipeline.decoder}
                plan.decoders[task] = pipeline.decoder
            else:
                given = {"given": latent_space_settings(args)}
        no_decoder, decoder = ({}, {}), (decoder_inputs, given)  # (inputs, config entries) of a stage's decoder

        demos = None
        if any(needs_demos(args, space) for space, _ in runs):
            cloning = {"task_id": task_id(task), "demos": {name: getattr(args.bc, name) for name in DEMO_FIELDS},
                       "max_episode_steps": args.ppo.max_episode_steps, **given}  # fmt: skip
            demos = graph.add("bc_demos", f"bc_demos {task}", cloning, {**lam_inputs, **decoder_inputs})
        for space in timed:
            # Every latent space steps the same decoded env (a variant's timed with --ppo): one timing serves them all.
            kind = "physical" if space_of(args, space) == "physical" else "decoded"
            inputs, extra = no_decoder if kind == "physical" else decoder
            timing = {"task_id": task_id(task), "ppo": ppo, "steps": args.throughput_steps, **extra}
            plan.speeds[(task, space)] = graph.add("rl_throughput", f"rl_throughput {task} {kind}", timing, inputs)
        for name, seed in runs:
            space = space_of(args, name)
            inputs, extra = no_decoder if space == "physical" else decoder
            if needs_demos(args, name):
                inputs = {**inputs, "demos": demos}
            run = {"task_id": task_id(task), "space": space, "total_timesteps": args.steps, "seed": seed,
                   "ppo": config_settings(ppo_of(args, name)),
                   "bc": dataclasses.asdict(args.bc) if space.startswith("latent-bc") else None,
                   "eval_every": args.eval_every, "eval_episodes": args.eval_episodes, **extra}  # fmt: skip
            plan.runs[(task, name, seed)] = graph.add("ppo", f"ppo {task} {name} seed {seed}", run, inputs)
    return plan


# ------------------------------------------------------------------------------ records
def export_run(args: Args, plan: BenchmarkPlan, root: Path, task: str, space: str, seed: int) -> Path:
    """Write the committed record of a finished ppo stage."""
    from latent_gym.atomic_files import write_json
    from latent_gym.study.cache import output_dir
    from latent_gym.study.cache import read_record as read_stage

    stage = plan.graph.stages[plan.runs[(task, space, seed)]]
    done = read_stage(root, stage)
    lam = decoder = report = None
    latent = space_of(args, space) != "physical"
    if latent and args.lam is not None:
        from latent_gym.decoders import read_decoder_info
        from latent_gym.study.pipeline_stages import decoder_errors

        lam, decoder = args.lam, args.decoder
        report = decoder_errors(read_decoder_info(decoder).get("extra", {}).get("report", {}))
    elif latent:
        decoder_stage = plan.graph.stages[plan.decoders[task]]
        lam = str(output_dir(args.work_dir, plan.graph.stages[decoder_stage.inputs["lam"]]))
        decoder = str(output_dir(args.work_dir, decoder_stage))
        report = read_stage(root, decoder_stage)["result"]
    record = {
        "task": task, "space": space, "seed": seed, "settings": run_settings(args, space), **done["result"],
        "wall_seconds": done["seconds"], "ppo": dataclasses.asdict(ppo_of(args, space)), "lam": lam, "decoder": decoder,
        "decoder_report": report, "finished": time.strftime("%Y-%m-%d"), "machine": machine(args), "stage": stage.key,
    }  # fmt: skip
    path = record_path(args, task, space, seed)
    write_json(path, record)
    return path


def export_speed(args: Args, plan: BenchmarkPlan, root: Path, task: str, space: str) -> None:
    """Add one throughput to the committed file, merged with what is on disk now (other processes write it too)."""
    from latent_gym.atomic_files import write_json
    from latent_gym.study.cache import read_record as read_stage

    speeds = read_speeds(args)
    speeds[(task, space)] = read_stage(root, plan.graph.stages[plan.speeds[(task, space)]])["result"]
    write_json(speeds_path(args), {"|".join(key): value for key, value in speeds.items()})  # a reader never sees half of it


def machine(args: Args) -> dict:
    parallel = "ray" if args.backend == "ray" else args.workers
    return {"cpu": platform.processor() or platform.machine(), "torch_threads": args.threads, "parallel_runs": parallel}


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


def plot_task(task: str, by_space: dict[str, list[dict]], out: Path, colours: dict[str, str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 3.6))
    for space, records in by_space.items():
        for record in records:
            curve = record["curve"]
            axis.plot(curve["steps"], np.array(curve["successes"]) / curve["episodes"], color=colours[space], alpha=0.25, lw=0.8)
        steps, rates = mean_curve(records)
        axis.plot(steps, rates, color=colours[space], lw=2, label=f"{space} ({len(records)} seed{'s' * (len(records) > 1)})")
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
    report = latent[0].get("decoder_report") if latent else None
    if report and report["val_mse"] is not None:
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


PARTITION_FLAGS = ("--tasks", "--spaces", "--seeds", "--threads", "--workers", "--backend", "--address", "--report-only",
                   "--work-dir", "--results-dir")  # fmt: skip
"""Flags that choose which runs a process trains, where and how fast, not how they are trained."""


def settings_flags(argv: list[str]) -> list[str]:
    """``argv`` without the partition flags (and their values): the settings the runs share."""
    kept, skipping = [], False
    for word in argv:
        if word.startswith("--"):
            skipping = word.partition("=")[0] in PARTITION_FLAGS
        if not skipping:
            kept.append(word)
    return kept


def _machine_line(records: list[dict]) -> str:
    """How the table's runs were trained, from their records (one value, or each value seen)."""
    machines = [r["machine"] for r in records]

    def values(key: str) -> str:
        return ", ".join(str(value) for value in dict.fromkeys(m[key] for m in machines))

    parallel = set(m["parallel_runs"] for m in machines)
    how = (
        "runs one at a time per process (processes with disjoint --spaces or --seeds may share the work)"
        if parallel == {1}
        else f"runs at a time per process: {values('parallel_runs')}"
    )
    return f"Machine: {values('cpu')}, torch threads {values('torch_threads')}, {how}."


def report(args: Args, argv: list[str]) -> Path:
    """The table and the PNGs from the records of ``args``' tasks and seeds (every space on disk)."""
    table, figures, notes, shown = [], [], [], []
    speeds = read_speeds(args)
    variants = parse_variants(args.variants, args.ppo)
    colours = {**COLOURS, **dict(zip(variants, VARIANT_COLOURS * len(variants)))}
    for spec in args.tasks:
        task, seeds = task_seeds(spec)
        by_space = {}
        for space in [*SPACES, *variants]:  # every setting on disk: processes with disjoint --spaces share one report
            records = [r for seed in seeds if (r := read_record(args, task, space, seed)) is not None]
            if records:
                by_space[space] = records
                shown += records
        if not by_space:
            continue
        target = final_success(by_space["physical"])[0] if "physical" in by_space else None
        for space, records in by_space.items():
            mean, (low, high), per_seed = final_success(records)
            reach = steps_to_reach(records, target) if target is not None and target > 0 else None
            sps = np.mean([r["train_steps_per_s"] for r in records])
            only = speeds.get((task, space)) or {}
            table.append(
                f"| {task} | {space} | {len(records)} | {mean:.0%} | {low:.0%}-{high:.0%} | "
                f"{', '.join(f'{v:.0%}' for v in per_seed)} | {'-' if reach is None else f'{reach:,}'} | {sps:,.0f} | "
                f"{only.get('steps_per_s', 0):,.0f} | {100 * only.get('decode_share', 0):.0f}% |"
            )
        png = Path(args.results_dir) / f"{args.name}_{task}.png"
        plot_task(task, by_space, png, colours)
        figures.append(f"![{task}]({png.name})")
        notes.append(task_note(task, by_space))
    pipeline = args.pipeline
    latent_spaces = (
        "the given --lam/--decoder."
        if args.lam
        else f"one pipeline per task ({pipeline.episodes} noisy {pipeline.expert_style}-expert episodes at "
        f"{pipeline.image_size} px, LAPO + {pipeline.regularizer.upper()} d_z {pipeline.latent_dim}, {pipeline.steps} LAM "
        "steps, MLP decoder)."
    )
    lines = [
        f"# PPO in the latent vs the physical action space ({max((r['finished'] for r in shown), default=time.strftime('%Y-%m-%d'))})",
        "",
        f"Command: `{' '.join(['python benchmarks/rl_latent_vs_physical.py', *settings_flags(argv)])}` (processes "
        "may split its runs with `--tasks`, `--spaces` and `--seeds`; the rows hold the runs recorded with its settings)",
        "",
        f"{_machine_line(shown) if shown else 'Machine: no runs recorded yet.'} "
        f"{args.steps:,} env steps per run, deterministic evaluation on {args.eval_episodes} fixed seeds every "
        f"{args.eval_every:,} steps. Final success: mean over seeds; interval: 95% Wilson over the pooled final "
        "evaluation episodes. Steps to physical's final: first evaluation where the seed-averaged curve reaches "
        "the physical agent's final mean success.",
        "",
        f"PPO (`latent_gym.rl.PPOConfig`): {config_settings(args.ppo)}. Latent spaces: {latent_spaces}"
        f" latent-bc's cloning (`latent_gym.rl.BCConfig`): {dataclasses.asdict(args.bc)}.",
        "",
        *(
            [
                "Variants (`--variants`, each the space named trained with these PPOConfig fields instead): "
                + "; ".join(f"{name}: {variant.space} with {variant.overrides}" for name, variant in variants.items())
                + ".",
                "",
            ]
            if variants
            else []
        ),
        "| task | space | seeds | final success | 95% interval | per seed | steps to physical's final | "
        "train env steps/s | env-only steps/s | decoding share |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *table,
        "",
        *notes,
        "",
        *figures,
        "",
    ]
    path = Path(args.results_dir) / f"{args.name}.md"
    path.write_text("\n".join(lines))
    return path


# ------------------------------------------------------------------------------ main
def run_plan(args: Args, plan: BenchmarkPlan, argv: list[str]) -> dict[str, str]:
    """Run the plan's stages; each finished run is exported (and the table rewritten) as it ends."""
    from latent_gym.stops import Stopped
    from latent_gym.study.backends import make_backend, run_stages
    from latent_gym.study.spec import Resources

    root = Path(args.work_dir).resolve()
    stages = list(plan.graph.stages.values())
    runs = {key: run for run, key in plan.runs.items()}
    speeds: dict[str, list[tuple[str, str]]] = {}  # one timing stage can serve several spaces
    for pair, key in plan.speeds.items():
        speeds.setdefault(key, []).append(pair)
    exported = []

    def progress(stage, record: dict) -> str:
        if record.get("state") == "done" and stage.key in runs:
            exported.append(export_run(args, plan, root, *runs[stage.key]))
            report(args, argv)
        for task, space in speeds.get(stage.key, []) if record.get("state") == "done" else []:
            export_speed(args, plan, root, task, space)
        return f"{len(exported)} of {len(runs)} runs recorded"

    log = lambda line: print(line, flush=True)  # noqa: E731
    log(f"{len(runs)} runs to train, {len(stages)} stages, in {root}")
    backend = make_backend(args.backend, args.workers, args.address, args.threads)
    resources = {stage.kind: Resources(num_cpus=args.threads) for stage in stages}
    try:
        return run_stages(root, stages, backend, resources, log, progress)
    except Stopped:
        backend.stop()  # the stages still running stop too (and checkpoint) before the pool closes
        raise
    finally:
        backend.close()


def main(args: Args, argv: list[str]) -> int:
    import torch

    torch.set_num_threads(args.threads)  # before any stage: torch's default oversubscribes a shared CPU
    records_dir(args).mkdir(parents=True, exist_ok=True)
    failed = 0
    if not args.report_only:
        states = run_plan(args, build_plan(args), argv)
        failed = sum(state != "done" for state in states.values())
    path = report(args, argv)
    print(f"wrote {path}", flush=True)
    if failed:
        print(f"rl_latent_vs_physical.py: {failed} stage(s) failed or were blocked; their logs are named above", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    import sys

    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args, flags=FLAGS)
    raise SystemExit(run_until_stopped("rl_latent_vs_physical.py", lambda: main(parsed, sys.argv[1:])))
