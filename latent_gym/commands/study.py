"""`latent-gym study`: the paper's design study as one resumable command (see docs/study.md).

    latent-gym study run SPEC --out DIR [--backend local|ray] [--workers N] [--address A] [--shard I/N] [--threads N]
    latent-gym study status DIR
    latent-gym study report DIR

SPEC is a TOML file or a preset name (``tiny``, ``cpu-small``, ``paper``). ``run`` exits 0 when
every stage of its cells finished, 1 when some failed (their logs stay in DIR; rerun to retry
them) and 2 for a bad spec or option.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Annotated

import tyro

SpecArg = Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="SPEC")]
DirArg = Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="DIR")]


@dataclass(frozen=True)
class RunConfig:
    """Run a study spec into a folder: every stage cached by the hash of its config and inputs, so a rerun resumes."""

    spec: SpecArg
    """A study spec (TOML file) or a preset name: tiny, cpu-small, paper."""
    out: str
    """Study folder (stage cache, logs, report.md, results.csv, figures/)."""
    backend: str = "local"
    """``local`` (this machine: in process, or a process pool with --workers) or ``ray`` (a Ray cluster)."""
    workers: int = 1
    """Local backend: stages run at once in spawned processes (1: in this process)."""
    address: str | None = None
    """Ray backend: the cluster address for ``ray.init`` (default: a running instance or a new local one)."""
    shard: str | None = None
    """Run only part I of N of the cells (``I/N``, e.g. ``0/2``); the shards of a spec partition its cells."""
    threads: int = 0
    """torch threads per local stage (0: the spec's ``[resources.<kind>] num_cpus``, 1 by default)."""
    log: str = "none"
    """Also log every training stage to ``tensorboard`` (event files in its output folder) or an offline
    ``wandb`` run (one per stage, named after it, grouped by the study folder, tagged by kind)."""
    dry_run: bool = False
    """Print the plan (cells, stages per kind, steps, episodes, what --out already holds, the time left
    at the mean duration of the finished stages of each kind) and run nothing."""

    def __post_init__(self) -> None:
        from latent_gym.config_checks import check_choice
        from latent_gym.study.backends import check_backend
        from latent_gym.study.plan import parse_shard
        from latent_gym.tracking import TRACKERS

        check_backend(self.backend, self.workers, self.address, self.threads)
        parse_shard(self.shard)
        check_choice("log", self.log, TRACKERS)


@dataclass(frozen=True)
class StatusConfig:
    """Show every cell of a study folder: done, running, failed (with its log), interrupted or pending."""

    dir: DirArg
    """Study folder (``latent-gym study run --out``)."""


@dataclass(frozen=True)
class ReportConfig:
    """Write report.md, results.csv and figures/ of a study folder from its finished stages."""

    dir: DirArg
    """Study folder (``latent-gym study run --out``)."""


COMMANDS = {
    "run": (RunConfig, "run (or resume) a study spec into a folder"),
    "status": (StatusConfig, "done / running / failed cells of a study folder"),
    "report": (ReportConfig, "rewrite report.md, results.csv and the figures of a study folder"),
}
Config = RunConfig
"""The config of the main subcommand (``latent-gym study run``)."""


def usage() -> str:
    lines = [f"  {name:<7} {help_text}" for name, (_, help_text) in COMMANDS.items()]
    return "\n".join(["usage: latent-gym study {run,status,report} ...   (latent-gym study COMMAND --help)", "", *lines])


def parse(argv, prog: str):
    """The config of ``latent-gym study <command> ...``."""
    from latent_gym.cli import parse as parse_flags

    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if argv else sys.stderr)
        raise SystemExit(0 if argv else 2)
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        raise ValueError(f"unknown study command {command!r}; commands: {', '.join(COMMANDS)}")
    return parse_flags(COMMANDS[command][0], rest, f"{prog} {command}")


def run(config) -> int:
    if isinstance(config, StatusConfig):
        from latent_gym.study import format_status

        print(format_status(config.dir))
        return 0
    if isinstance(config, ReportConfig):
        from latent_gym.study import write_report

        print(write_report(config.dir))
        return 0
    from latent_gym.study import format_status, run_study

    if config.dry_run:
        from latent_gym.study.runner import plan_summary

        print(plan_summary(config.spec, config.out, config.shard))
        return 0
    result = run_study(
        config.spec,
        config.out,
        backend=config.backend,
        workers=config.workers,
        address=config.address,
        shard=config.shard,
        threads=config.threads,
        tracking=config.log,
    )
    print(format_status(config.out))
    if not result.ok:
        print(f"latent-gym study: {result.failed} stage(s) failed or were blocked; their logs are listed above", file=sys.stderr)
    return 0 if result.ok else 1
