"""Where a figure came from: the machine, the date and the source commit, for result files."""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path


def machine_description() -> str:
    """For example ``2-core x86_64 (AMD EPYC), no GPU``."""
    model = platform.processor() or "unknown CPU"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith("model name")]
        model = names[0] if names else model
    try:
        import torch

        gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    except ImportError:
        gpu = "GPU unknown"
    return f"{os.cpu_count()}-core {platform.machine()} ({model}), {gpu}"


def source_commit() -> str:
    """The short commit of the source tree, with ``+changes`` when it has uncommitted ones; ``unknown`` outside git."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], capture_output=True, text=True, cwd=root)
        return done.stdout.strip() if done.returncode == 0 else ""

    commit = git("rev-parse", "--short", "HEAD")
    if not commit:
        return "unknown"
    return commit + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def command_line(argv: list[str] | None = None) -> str:
    """``python <script> <flags>`` of this run (``argv``, default ``sys.argv``), quoted as a shell would need."""
    return " ".join(shlex.quote(part) for part in ["python", *(sys.argv if argv is None else argv)])


def provenance_line(argv: list[str] | None = None) -> str:
    """``Measured <date> on <machine>, commit <sha>: `<command>` `` for the head of a result file."""
    return (
        f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {machine_description()}, commit {source_commit()}: `{command_line(argv)}`"
    )
