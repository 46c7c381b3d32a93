"""Integration strategies benchmark: closed-loop success of policies trained with latent actions.

Per robot family (Franka: LiftCube + OpenDrawer, one policy told apart by the instruction;
ALOHA: PressStapler) the benchmark builds a study spec and runs it with the study runner
(``latent_gym.study.run_study``): action-free episodes and a few labelled demos per task from the
scripted experts, one LAPO + VAE d_z=32 LAM, every strategy of the registry
(``latent_gym.policies.strategies.STRATEGIES``) crossed with the training seeds and the random
shift (the study's ``random_shift`` axis: 4 px and none, the paper's setting), each policy
evaluated on every task's fixed seeds. A second spec per family trains ``upper``: scratch on as
many labelled episodes as the action-free set has.

    WORK/<family>/          the family's study folder (``latent-gym study status WORK/franka``)
    WORK/<family>-upper/    its upper bound's study folder

Every stage is cached by the hash of its config, so a stopped run is resumed by the same
command, and ``--workers``, ``--backend ray`` and ``--shard I/N`` spread it as they do
``latent-gym study run``. Each evaluated cell is then exported as a small record
(:class:`CellRecord`) to ``--results-dir/<name>_cells/<family>/seed<k>/<strategy>.shift<px>.json``,
and the tables are rendered from those records alone: they are committed with the tables, so
``--report-only`` rebuilds the tables where the work dir is gone. A record made with other
settings belongs to another table and is left out. Records of schema 1
(``<strategy>[-noshift].json``, made before the benchmark ran through the study runner) render
beside them.

    python benchmarks/integration_strategies.py                   # seed 0, both families, shift 4 and none
    python benchmarks/integration_strategies.py --seeds 0 1 2 --workers 2
    python benchmarks/integration_strategies.py --families franka --train.steps 300 --eval.episodes 4   # a quick look
    python benchmarks/integration_strategies.py --report-only --train.lam-steps 1000 --train.steps 2000 \
        --train.pretrain-steps 2000                               # the committed table, from its records
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from latent_gym.config_checks import check_choice, check_int
from latent_gym.evaluation import EvalResult, read_eval
from latent_gym.policies.strategies import STRATEGIES
from latent_gym.study import Cell, Plan, Stage, StudySpec, build_plan, paper, run_study, spec_from_text
from latent_gym.study.layout import PLAN_FILE
from latent_gym.study.table import GENERATION_KEYS

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULT_NAME = "integration_strategies"
UPPER = "upper"
"""Not a strategy: the registry's ``scratch`` trained on as many labelled episodes as the action-free set has."""
BASELINE = "scratch"
PAPER_SHIFT = 0
"""The paper's augmentation: none."""
PAPER_RANKING = f"{paper.strategy_ranking()} (the paper's Fig. on action heads)"
RECORD_SCHEMA = 2
LEGACY_MACHINE = "x86_64, 2 CPU cores, no GPU"
"""Where the schema-1 records were made (the tables of that version printed it so)."""


def strategy_order() -> tuple[str, ...]:
    """Row order: the registry's strategies (read when asked: tests register toy ones), then ``upper``."""
    return (*STRATEGIES.names(), UPPER)


@dataclass(frozen=True)
class Family:
    name: str
    envs: tuple[str, ...]
    """Env ids, in collection order (the study gives task i's episodes seeds from 100,000 i)."""
    chunk_size: int
    action_steps: int
    execution: str = "ensemble"
    """How chunks run in evaluation: temporal ensembling measured best on LiftCube's upper bound
    (78% vs 66-68% open-loop over 4-8 steps and 34% re-planning every step, 50 episodes each)."""


FAMILIES = {
    "franka": Family("franka", ("latent_gym/FrankaLiftCube-v0", "latent_gym/FrankaOpenDrawer-v0"), chunk_size=8, action_steps=4),
    "aloha": Family("aloha", ("latent_gym/AlohaPressStapler-v0",), chunk_size=16, action_steps=8),
}


def task_name(env_id: str) -> str:
    """``latent_gym/FrankaLiftCube-v0`` -> ``FrankaLiftCube``: how tables and records name a task."""
    from gymnasium.envs.registration import parse_env_id

    return parse_env_id(env_id.rsplit(":", 1)[-1])[1]


# ------------------------------------------------------------------------------------ flags
@dataclass(frozen=True)
class DataArgs:
    """The recordings of every task (scripted experts)."""

    episodes: int = 200
    """Action-free episodes per task (Stage I trains on them, Stage II labels them)."""
    demos: int = 10
    """Labelled demos per task (Stage III)."""
    probe: int = 10
    """Labelled episodes per task the LAM's proxy metrics are measured on (the study's score stage; not in the table)."""
    image_size: int = 64
    """Frame side in pixels (LAM and policy)."""
    expert_style: Literal["fast", "human"] = "fast"
    """The experts' pace: ``fast`` (the committed tables) or ``human`` (the collection default)."""

    def __post_init__(self) -> None:
        for name in ("episodes", "demos", "probe"):
            check_int(name, getattr(self, name), minimum=2)
        check_int("image_size", self.image_size, minimum=16)


@dataclass(frozen=True)
class TrainArgs:
    """Optimizer steps and batch size of the LAM and of the policy stages."""

    lam_steps: int = 2000
    """The family's LAM."""
    pretrain_steps: int = 3000
    """Each pretraining stage (Stage II, the JAP model, the video pretraining)."""
    steps: int = 3000
    """Each final stage; JAP's one stage runs both budgets (pretrain + final steps: step-matched with JAP-DAP)."""
    batch_size: int = 64
    """Samples per optimizer step of every stage."""

    def __post_init__(self) -> None:
        for name in ("lam_steps", "pretrain_steps", "steps", "batch_size"):
            check_int(name, getattr(self, name), minimum=1)


@dataclass(frozen=True)
class EvalArgs:
    """Closed-loop evaluation of every policy on each task's fixed seeds (the same for every policy)."""

    episodes: int = 50
    """Episodes per task and policy."""
    num_envs: int = 2
    """Sub-envs of the vector env."""
    vectorization_mode: Literal["async", "sync"] = "async"
    """``async`` (a process per sub-env) or ``sync``."""
    videos: int = 2
    """MP4s of each task's first this many episodes."""

    def __post_init__(self) -> None:
        check_int("episodes", self.episodes, minimum=1)
        check_int("num_envs", self.num_envs, minimum=1)
        check_int("videos", self.videos, minimum=0)


@dataclass(frozen=True)
class Args:
    """Closed-loop success of the integration strategies per robot family, run by the study runner."""

    work_dir: Path = Path("runs/bench_is")
    """Study folders, one per family and one per family's upper bound (stage caches, reused)."""
    families: tuple[str, ...] = tuple(FAMILIES)
    """Robot families to run (franka, aloha)."""
    seeds: tuple[int, ...] = (0,)
    """Training seeds."""
    strategies: tuple[str, ...] = ()
    """Registry strategies and ``upper`` to train (none given: all of them)."""
    random_shift: tuple[int, ...] = (4, PAPER_SHIFT)
    """Random-shift pixels of every policy stage, an axis of the study (0: none, the paper's setting)."""
    proprio: bool = False
    """Tables of policies that also read the proprioceptive state (``--report-only``: the runner trains view-only policies)."""
    data: DataArgs = field(default_factory=DataArgs)
    train: TrainArgs = field(default_factory=TrainArgs)
    eval: EvalArgs = field(default_factory=EvalArgs)
    backend: str = "local"
    """``local`` (this machine; a process pool with --workers) or ``ray``."""
    workers: int = 1
    """Local backend: stages run at once in spawned processes (1: in this process)."""
    address: str | None = None
    """Ray backend: the cluster address."""
    shard: str | None = None
    """Run only part I of N of each study's cells (``I/N``)."""
    threads: int = 2
    """torch threads per stage."""
    name: str = DEFAULT_NAME
    """Stem of the result files and of the records' folder under --results-dir."""
    results_dir: Path = RESULTS
    """Tables, plot and cell records."""
    report_only: bool = False
    """Rewrite the tables from the cell records; train nothing."""

    def __post_init__(self) -> None:
        from latent_gym.study.backends import check_backend
        from latent_gym.study.plan import parse_shard

        for family in self.families:
            check_choice("families", family, list(FAMILIES))
        for strategy in self.strategies:
            check_choice("strategies", strategy, strategy_order())
        for value in (*self.seeds, *self.random_shift):
            check_int("seeds and random_shift", value, minimum=0)
        check_backend(self.backend, self.workers, self.address, self.threads)
        parse_shard(self.shard)
        if self.proprio and not self.report_only:
            raise ValueError(
                "--proprio works with --report-only only: the study runner trains view-only policies "
                "(its collect and policy stages take no proprio setting yet)"
            )

    @property
    def chosen_strategies(self) -> tuple[str, ...]:
        return tuple(name for name in strategy_order() if not self.strategies or name in self.strategies)


SETTINGS = {
    "episodes": ("data", "episodes"),
    "demos": ("data", "demos"),
    "image_size": ("data", "image_size"),
    "expert_style": ("data", "expert_style"),
    "lam_steps": ("train", "lam_steps"),
    "pretrain_steps": ("train", "pretrain_steps"),
    "steps": ("train", "steps"),
    "batch_size": ("train", "batch_size"),
    "eval_episodes": ("eval", "episodes"),
    "proprio": ("", "proprio"),
}
"""Record setting -> (flag group, field): what a table is made with; a record made with other settings is another table's."""
LEGACY_SETTINGS = {"expert_style": "fast", "batch_size": 64, "proprio": False}
"""Settings schema-1 records lack: that version always used fast experts and batches of 64; ``proprio`` came later, off before."""


def settings(args: Args) -> dict:
    return {key: getattr(getattr(args, group) if group else args, name) for key, (group, name) in SETTINGS.items()}


def flag(key: str, value) -> str:
    """The command-line form of one setting (a switch is named alone)."""
    group, name = SETTINGS[key]
    option = "--" + (f"{group}." if group else "") + name.replace("_", "-")
    return option if value is True else f"{option} {value}"


# ------------------------------------------------------------------------------------ specs
def family_spec(family: Family, args: Args, upper: bool) -> StudySpec:
    """The study spec (docs/study.md) of ``family``'s strategies, or with ``upper`` of its upper bound:
    scratch on as many labelled demos as there are action-free episodes (the plan collects every
    dataset kind, so that study's videos and probe sets are the smallest allowed: it reads neither)."""
    data, train, evaluation, text = args.data, args.train, args.eval, json.dumps  # JSON values read the same in TOML
    name = f"integration-{family.name}" + ("-upper" if upper else "")
    strategies = [BASELINE] if upper else [strategy for strategy in args.chosen_strategies if strategy != UPPER]
    spec = f"""\
name = {text(name)}
description = "benchmarks/integration_strategies.py: the {family.name} family{" (upper bound)" if upper else ""}"

[tasks]
envs = {text(list(family.envs))}

[axes]
paradigm = ["lapo"]
regularizer = {{ vae = ["recommended"] }}
latent_dim = [32]
strategy = {text(strategies)}
random_shift = {text(list(args.random_shift))}
seed = {text(list(args.seeds))}

[collect]
videos = {2 if upper else data.episodes}
demos = {data.episodes if upper else data.demos}
probe = {2 if upper else data.probe}
image_size = {data.image_size}
expert_style = {text(data.expert_style)}

[lam_training]
steps = {train.lam_steps}
batch_size = {train.batch_size}
val_every = {max(train.lam_steps // 4, 1)}

[policy]
chunk_size = {family.chunk_size}
action_steps = {family.action_steps}
execution = {text(family.execution)}

[pretrain]
steps = {train.pretrain_steps}
batch_size = {train.batch_size}

[final]
steps = {train.steps}
batch_size = {train.batch_size}

[eval]
episodes = {evaluation.episodes}
num_envs = {evaluation.num_envs}
vectorization_mode = {text(evaluation.vectorization_mode)}
video_episodes = {evaluation.videos}
"""
    return spec_from_text(spec, f"benchmarks/integration_strategies.py ({name})")


def family_studies(family: Family, args: Args) -> list[tuple[StudySpec, Path, bool]]:
    """(spec, study folder, is the upper bound) of the family's studies, upper first: it says early
    whether the policy stack is competent at all."""
    chosen = args.chosen_strategies
    studies = [(True, args.work_dir / f"{family.name}-upper")] if UPPER in chosen else []
    if any(name != UPPER for name in chosen):
        studies.append((False, args.work_dir / family.name))
    return [(family_spec(family, args, upper), root, upper) for upper, root in studies]


def run_family(family: Family, args: Args) -> bool:
    """Run the family's studies and export their evaluated cells; False if a stage failed."""
    ok = True
    for spec, root, upper in family_studies(family, args):
        plan = build_plan(spec)
        try:
            run = run_study(
                spec, root, backend=args.backend, workers=args.workers, address=args.address, shard=args.shard,
                threads=args.threads, report=False,
            )  # fmt: skip
            ok = ok and run.ok
        finally:  # a stopped run still exports the cells it finished
            export_records(plan, root, family, args, upper)
    return ok


# ---------------------------------------------------------------------------------- records
@dataclass(frozen=True)
class TaskResult:
    env_id: str
    successes: tuple[bool, ...]
    """Per evaluation episode, in seed order (episode i ran seed 1,000,000 + i)."""
    env_steps_per_s: float
    """Evaluation speed (NaN where not measured)."""


def _task_result(result: EvalResult) -> TaskResult:
    """What a record keeps of one task's evaluation (read with ``latent_gym.evaluation.read_eval``)."""
    return TaskResult(result.env_id, tuple(episode.success for episode in result.episodes), result.env_steps_per_s)


@dataclass(frozen=True)
class CellRecord:
    """One evaluated cell, as exported to ``<name>_cells/<family>/seed<k>/<strategy>.shift<px>.json``:

    ``{"schema": 2, "family": "franka", "strategy": "jap" (a registry name or "upper"), "seed": 0,
    "random_shift": 0, "settings": {episodes, demos, image_size, expert_style, lam_steps,
    pretrain_steps, steps, batch_size, eval_episodes, proprio}, "stage_steps": [{"stage": "JAP", "steps": 4000},
    {"stage": "final", "steps": 2000}] (pretraining first), "samples_per_s": (its final stage's),
    "eval": {task: {"env_id", "successes": [bool per episode], "env_steps_per_s"}}, "identity":
    {"study": folder name, "cell": cell id, "stages": {role: stage key} (the hashes of the configs of
    its data, LAM, annotation, training and evaluation stages), "data_fingerprint",
    "lam_fingerprint", "annotation_fingerprint" (the sha256 of the bytes they made, as
    ``latent_gym.study.table.cell_rows`` names them)}, "machine", "commit"}``.

    Schema-1 records (``<strategy>[-noshift].json``) read as the same, with ``identity`` None.
    """

    family: str
    strategy: str
    seed: int
    random_shift: int
    settings: dict
    stage_steps: tuple[tuple[str, int], ...]
    samples_per_s: float
    eval: dict[str, TaskResult]
    identity: dict | None = None
    machine: str = LEGACY_MACHINE
    commit: str | None = None
    schema: int = RECORD_SCHEMA

    @property
    def generation(self) -> str:
        """The bytes of the data, LAM and annotation the cell learned from: a row pools one generation."""
        if self.identity is None:
            return "schema 1"
        return "/".join((self.identity.get(key) or "-")[:6] for key in GENERATION_KEYS)

    def to_json(self) -> dict:
        document = asdict(self)
        document["stage_steps"] = [{"stage": stage, "steps": steps} for stage, steps in self.stage_steps]
        return document

    @classmethod
    def from_json(cls, data: dict) -> CellRecord:
        evals = {task: TaskResult(**{**value, "successes": tuple(value["successes"])}) for task, value in data["eval"].items()}
        steps = tuple((entry["stage"], int(entry["steps"])) for entry in data["stage_steps"])
        return cls(**{**data, "stage_steps": steps, "eval": evals})

    @classmethod
    def from_legacy(cls, family: str, seed: int, stem: str, data: dict) -> CellRecord:
        """A schema-1 record: ``-noshift`` cells had the shift off in their final stage only, the rest
        the ``random_shift`` setting everywhere; Stage II ran --pretrain-steps, a model another
        strategy's run trains (JAP) and every final stage --steps."""
        values = {**LEGACY_SETTINGS, **data["settings"]}
        shift = values.pop("random_shift")
        name = stem.removesuffix("-noshift")
        entry = STRATEGIES[BASELINE if name == UPPER else name]
        source = entry.pretraining
        if name != stem and source is not None:
            raise ValueError(f"{stem}: its pretraining kept the shift, so it is a row of neither setting")
        stage_steps = [("final", values["steps"])]
        if source is not None:
            title = source.title if source.alone else STRATEGIES[source.trained_by].label
            stage_steps.insert(0, (title, values["pretrain_steps"] if source.alone else values["steps"]))
        evals = {task: _task_result(read_eval(info).results[0]) for task, info in data["eval"].items()}
        return cls(
            family, name, seed, PAPER_SHIFT if name != stem else shift, values, tuple(stage_steps),
            data.get("samples_per_s", math.nan), evals, schema=1,
        )  # fmt: skip


def cells_dir(args: Args) -> Path:
    return args.results_dir / f"{args.name}_cells"


def record_path(args: Args, record: CellRecord) -> Path:
    return cells_dir(args) / record.family / f"seed{record.seed}" / f"{record.strategy}.shift{record.random_shift}.json"


def training_stages(plan: Plan, cell: Cell) -> list[Stage]:
    """The cell's training stages, its pretraining first and its final stage last."""
    chain = [plan.stages[cell.stages["policy"]]]
    while "pretrained" in chain[0].inputs:
        chain.insert(0, plan.stages[chain[0].inputs["pretrained"]])
    return chain


def stage_title(stage: Stage, final: bool) -> str:
    """``final``, or what the strategy's entry calls the model the stage trains (``Stage II``, ``JAP``)."""
    if final:
        return "final"
    entry = STRATEGIES[stage.config["strategy"]]
    return entry.pretraining.title if stage.kind == "pretrain" else entry.label


def export_records(plan: Plan, root: Path, family: Family, args: Args, upper: bool) -> int:
    """Write the record of every cell of ``plan`` whose evaluation is done in ``root``; a record of
    the same identity (stage keys and fingerprints) is kept as it is: it names the machine that
    exported it first."""
    from latent_gym.atomic_files import write_json
    from latent_gym.provenance import machine_description, source_commit
    from latent_gym.study.cache import output_dir, read_record
    from latent_gym.study.table import cell_rows

    if not (root / PLAN_FILE).is_file():  # stopped before the runner wrote its plan: nothing ran
        return 0
    fingerprints = {row["cell"]: {key: row[key] for key in GENERATION_KEYS} for row in cell_rows(root)}
    exported = 0
    for cell in plan.cells:
        evaluation = plan.stages[cell.stages["eval"]]
        if (read_record(root, evaluation) or {}).get("state") != "done":
            continue
        chain = training_stages(plan, cell)
        results = [read_record(root, stage)["result"] for stage in chain]
        evals = {task_name(task.env_id): _task_result(task) for task in read_eval(output_dir(root, evaluation)).results}
        record = CellRecord(
            family.name, UPPER if upper else cell.strategy, cell.seed, cell.random_shift, settings(args),
            tuple((stage_title(stage, stage is chain[-1]), int(result["steps"])) for stage, result in zip(chain, results)),
            results[-1]["samples_per_s"], evals,
            {"study": root.name, "cell": cell.id, "stages": dict(cell.stages), **fingerprints.get(cell.id, {})},
            machine_description(), source_commit(),
        )  # fmt: skip
        path = record_path(args, record)
        if path.is_file() and json.loads(path.read_text()).get("identity") == record.identity:
            continue
        write_json(path, record.to_json())
        exported += 1
    return exported


def read_records(args: Args) -> list[CellRecord]:
    """Every record made with ``args``' settings; where a cell has records of both schemas, the newer."""
    wanted = settings(args)
    found: dict[tuple, CellRecord] = {}
    for path in sorted(cells_dir(args).glob("*/seed*/*.json")):
        data = json.loads(path.read_text())
        if "schema" in data:
            record = CellRecord.from_json(data)
        else:
            record = CellRecord.from_legacy(path.parts[-3], int(path.parent.name.removeprefix("seed")), path.stem, data)
        key = (record.family, record.seed, record.strategy, record.random_shift)
        if record.settings == wanted and (key not in found or record.schema > found[key].schema):
            found[key] = record
    return list(found.values())


# ----------------------------------------------------------------------------------- report
def table_rows(records: list[CellRecord]) -> list[dict]:
    """One row per family, task, strategy, shift, stage steps and generation, pooled over its seeds."""
    import numpy as np

    from latent_gym.evaluation.results import wilson_interval
    from latent_gym.evaluation.statistics import pooled_success

    groups: dict[tuple, list[tuple[CellRecord, TaskResult]]] = {}
    for record in records:
        for task, result in record.eval.items():
            key = (record.family, task, record.strategy, record.random_shift, record.stage_steps, record.generation)
            groups.setdefault(key, []).append((record, result))
    order = strategy_order()
    generations: dict[tuple, set] = {}
    for family, task, strategy, shift, _, generation in groups:
        generations.setdefault((family, task, strategy, shift), set()).add(generation)

    def sort_key(key):
        rank = order.index(key[2]) if key[2] in order else len(order)
        return key[0], key[1], -key[3], rank, key[4], key[5]

    rows = []
    for key in sorted(groups, key=sort_key):
        family, task, strategy, shift, stage_steps, generation = key
        members = sorted(groups[key], key=lambda member: member[0].seed)
        pooled = pooled_success({record.seed: (sum(result.successes), len(result.successes)) for record, result in members})
        successes, n = sum(s for s, _ in pooled.unit_counts), sum(e for _, e in pooled.unit_counts)
        label = STRATEGIES[strategy].label if strategy in STRATEGIES else strategy
        if len(generations[(family, task, strategy, shift)]) > 1:
            label += f" [{generation}]"
        speeds = [result.env_steps_per_s for _, result in members if not math.isnan(result.env_steps_per_s)]
        rows.append({
            "family": family, "task": task, "strategy": strategy, "label": label, "random_shift": shift,
            "stage_steps": [list(step) for step in stage_steps], "generation": generation,
            "success": pooled.rate,
            # By seed; one seed has no seed spread to resample: its episodes' Wilson interval, marked so.
            "ci95": [pooled.low, pooled.high] if pooled.n_units > 1 else list(wilson_interval(successes, n)),
            "ci95_by": "seeds" if pooled.n_units > 1 else "one seed's episodes (Wilson)",
            "per_seed": dict(zip(pooled.labels, pooled.unit_rates)), "successes": successes, "n": n, "seeds": pooled.labels,
            "samples_per_s": float(np.mean([record.samples_per_s for record, _ in members])),
            "env_steps_per_s": float(np.mean(speeds)) if speeds else math.nan,
        })  # fmt: skip
    return rows


def shift_text(shift: int) -> str:
    return f"{shift} px" if shift != PAPER_SHIFT else "none (paper)"


def table_commands(args: Args, records: list[CellRecord]) -> str:
    """The commands that train every cell of ``records``: per family, one per set of seeds and shifts
    (with the strategies and settings that differ from the defaults)."""
    defaults = Args()
    default_settings = settings(defaults)
    common = [flag(key, value) for key, value in settings(args).items() if value != default_settings[key]]
    if args.name != DEFAULT_NAME:
        common.insert(0, f"--name {args.name}")
    order = strategy_order()
    commands = []
    for family in sorted({record.family for record in records}):
        seeds_of: dict[tuple, set] = {}
        for record in records:
            if record.family == family:
                seeds_of.setdefault((record.strategy, record.random_shift), set()).add(record.seed)
        shifts_of: dict[tuple, set] = {}
        for (strategy, shift), seeds in seeds_of.items():
            shifts_of.setdefault((strategy, tuple(sorted(seeds))), set()).add(shift)
        groups: dict[tuple, list] = {}
        for (strategy, seeds), shifts in shifts_of.items():
            groups.setdefault((seeds, tuple(sorted(shifts, reverse=True))), []).append(strategy)
        for (seeds, shifts), strategies in sorted(groups.items()):
            parts = [f"--families {family}", f"--seeds {' '.join(map(str, seeds))}"]
            if set(strategies) != set(order):
                parts.append(
                    "--strategies " + " ".join(sorted(strategies, key=lambda s: order.index(s) if s in order else len(order)))
                )
            if shifts != defaults.random_shift:
                parts.append(f"--random-shift {' '.join(map(str, shifts))}")
            commands.append(f"`python benchmarks/integration_strategies.py {' '.join(parts + common)}`")
    return " and ".join(commands) or "`python benchmarks/integration_strategies.py`"


def write_report(args: Args, speeds: dict[str, float]) -> str:
    """Markdown + JSON of success per family, task, strategy and shift (pooled over seeds), plus a PNG."""
    from latent_gym.atomic_files import write_text
    from latent_gym.policies import PolicyConfig

    records = read_records(args)
    rows = table_rows(records)
    data, train = args.data, args.train
    legacy = sum(record.schema == 1 for record in records)
    machines = sorted({record.machine for record in records}) or ["none yet"]
    lines = [
        "# Integration strategies: closed-loop success",
        "",
        f"{table_commands(args, records)} ({data.episodes} action-free episodes and {data.demos} labelled demos per task, "
        f"{data.expert_style} scripted experts, {data.image_size} px front view"
        f"{' and the proprioceptive state' if args.proprio else ''}; LAPO + VAE d_z=32 LAM ({train.lam_steps} steps); "
        f"pretraining stages {train.pretrain_steps} steps, final stages {train.steps} steps (each row lists its stages' "
        f"steps, pretraining first), batch {train.batch_size}; {args.eval.episodes} evaluation episodes per task and seed "
        "from seed 1,000,000). `upper` is scratch trained on as many labelled episodes as the "
        "action-free set has.",
        "",
        f"Stand-ins: the policy is a small {PolicyConfig().backbone} (width {PolicyConfig().width}) trained from scratch, not "
        "the paper's pretrained Qwen3-VL-4B VLM; the LAM is a small conv LAPO, not the paper's 700M transformer. "
        "Augmentation: each row's random shift, on every policy stage of its cells; `none (paper)` is the paper's "
        "setting (it uses no augmentation).",
        "",
    ]  # fmt: skip
    if legacy:
        lines += [
            f"{legacy} of the {len(records)} cells are schema-1 records, made before the benchmark ran through the study "
            "runner: in those, `upper` trained on the action-free episodes with their labels, JAP's one stage ran the "
            "final-stage steps, and a row without the shift had it off in its final stage (these strategies have no other).",
            "",
        ]  # fmt: skip
    if any("[" in row["label"] for row in rows):
        lines += [
            "A label in brackets names the generation of the cells its row pools (the data/LAM/annotation "
            "fingerprints; `schema 1`: records made before fingerprints): rows never pool two generations.",
            "",
        ]  # fmt: skip
    lines += [
        f"Machine: {'; '.join(machines)}. Success: the mean of the seeds' rates, with a 95% interval that resamples "
        "seeds, then episodes within them (cluster bootstrap); a row of one seed gives its episodes' Wilson interval, "
        "marked `(1 seed)`.",
        "",
        "| family | task | strategy | random shift | success | 95% interval (by seed) | per seed | "
        "episodes | seeds | stage steps | train samples/s | eval env-steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for row in rows:
        low, high = row["ci95"]
        interval = f"{low:.0%}-{high:.0%}" + ("" if row["ci95_by"] == "seeds" else " (1 seed)")
        per_seed = " / ".join(f"{100 * rate:.0f}" for rate in row["per_seed"].values()) + "%"
        lines.append(
            f"| {row['family']} | {row['task']} | {row['label']} | {shift_text(row['random_shift'])} | {row['success']:.0%} | "
            f"{interval} | {per_seed} | {row['n']} | {','.join(map(str, row['seeds']))} | "
            f"{' + '.join(str(steps) for _, steps in row['stage_steps'])} | {row['samples_per_s']:.0f} | "
            f"{row['env_steps_per_s']:.0f} |"
        )
    if speeds:
        lines += ["", "Bare vector env (random actions, same sub-env count and image size): "
                  + ", ".join(f"{env} {rate:.0f} env-steps/s" for env, rate in speeds.items()) + "."]  # fmt: skip
    lines += ["", f"The paper's ranking: {PAPER_RANKING}.", ""]
    text = "\n".join(lines)
    write_text(args.results_dir / f"{args.name}.md", text)
    arguments = {key: value for key, value in asdict(args).items() if key != "results_dir"}  # no machine's path
    document = {"rows": rows, "bare_env_steps_per_s": speeds, "args": arguments}
    write_text(args.results_dir / f"{args.name}.json", json.dumps(document, indent=1, default=str) + "\n")
    plot(rows, args.results_dir / f"{args.name}.png")
    return text


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    tasks = sorted({row["task"] for row in rows})
    if not tasks:
        return
    figure, axes = plt.subplots(1, len(tasks), figsize=(4.6 * len(tasks), 3.6), squeeze=False)
    for axis, task in zip(axes[0], tasks):
        mine = [row for row in rows if row["task"] == task]
        names = [f"{row['label']}, {shift_text(row['random_shift']).split(' (')[0]}" for row in mine]
        values = [row["success"] for row in mine]
        intervals = [row["ci95"] for row in mine]
        errors = [[v - low for v, (low, _) in zip(values, intervals)], [high - v for v, (_, high) in zip(values, intervals)]]
        colours = ["#4c72b0" if row["random_shift"] != PAPER_SHIFT else "#dd8452" for row in mine]
        axis.bar(names, values, yerr=errors, capsize=3, color=colours)
        axis.set_ylim(0, 1)
        axis.set_title(task, fontsize=10)
        axis.tick_params(axis="x", rotation=60, labelsize=7)
        axis.set_ylabel("success (95% interval)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


# ------------------------------------------------------------------------------- bare speed
def bare_env_steps_per_s(env_id: str, args: Args, steps: int = 400) -> float:
    """Random actions in the vector env the evaluation uses (pixels at the policy's size)."""
    import time

    import gymnasium as gym
    import numpy as np

    from latent_gym.envs.rendering import fork_safe_vector_kwargs

    envs = gym.make_vec(
        env_id, num_envs=args.eval.num_envs, vectorization_mode=args.eval.vectorization_mode,
        vector_kwargs=fork_safe_vector_kwargs(None) if args.eval.vectorization_mode == "async" else {},
        obs_type="pixels", image_size=args.data.image_size,
    )  # fmt: skip
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps // args.eval.num_envs):
        envs.step(
            rng.uniform(envs.single_action_space.low, envs.single_action_space.high, envs.action_space.shape).astype(np.float32)
        )
    rate = steps / (time.perf_counter() - start)
    envs.close()
    return rate


def bare_speeds(args: Args, family: Family | None = None) -> dict[str, float]:
    """Bare vector env steps/s per task, kept beside the cell records; with ``family``, its tasks
    not measured yet are measured first."""
    from latent_gym.atomic_files import write_json

    path = cells_dir(args) / "bare_env_steps_per_s.json"
    speeds = json.loads(path.read_text()) if path.is_file() else {}
    missing = [env for env in (family.envs if family is not None else ()) if task_name(env) not in speeds]
    for env in missing:
        speeds[task_name(env)] = bare_env_steps_per_s(env, args)
    if missing:
        write_json(path, speeds)
    return speeds


def main(args: Args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.report_only:
        print(write_report(args, bare_speeds(args)), flush=True)
        return 0
    ok, text = True, ""
    for name in args.families:  # one family at a time: its table fills before the next one starts
        ok = run_family(FAMILIES[name], args) and ok
        text = write_report(args, bare_speeds(args, FAMILIES[name]))
    print(text, flush=True)
    if not ok:
        print(
            "integration_strategies.py: some stages failed; their logs are in the study folders (rerun to retry)", file=sys.stderr
        )
    return 0 if ok else 1


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("integration_strategies.py", lambda: main(parsed)))
