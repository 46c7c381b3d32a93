"""The study's cache on disk: one folder per stage key, a status record, a lock and a log.

    DIR/stages/<kind>/<key>/
        stage.json    {"kind", "key", "name", "config", "inputs", "state", "attempts", "seconds",
                       "started", "finished", "host", "pid", "result", "error", "fingerprint"}
        output/       what the stage made (a recording, a checkpoint, eval files)
        log.txt       everything the stage printed, and the traceback of a failure
        lock          held while a process runs the stage (host, pid; touched every 20 s)

``state`` is ``running``, ``done``, ``failed`` or ``interrupted``. A stage is finished only once
``stage.json`` says ``done``; that record is written (to a temporary name, then renamed) after
the output is complete, so a kill at any moment leaves the stage unfinished, never half-done.
Stages whose libraries resume (collection, LAM and policy training, annotation) keep their
partial output and continue it; the others write into ``staging/`` and rename it to ``output/``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from latent_gym.atomic_files import write_text
from latent_gym.study.fingerprints import output_fingerprint
from latent_gym.study.plan import Stage
from latent_gym.tracking import labelled_runs

STAGES_DIR = "stages"
RECORD_FILE = "stage.json"
OUTPUT_DIR = "output"
STAGING_DIR = "staging"
LOG_FILE = "log.txt"
LOCK_FILE = "lock"
HEARTBEAT_S = 20.0
STALE_AFTER_S = 300.0
"""A lock not touched for this long (another machine's crashed run) is taken over."""
STATES = ("pending", "running", "done", "failed", "interrupted", "blocked")


def stage_dir(root: str | os.PathLike, stage: Stage | dict) -> Path:
    kind, key = (stage.kind, stage.key) if isinstance(stage, Stage) else (stage["kind"], stage["key"])
    return Path(root) / STAGES_DIR / kind / key


def output_dir(root: str | os.PathLike, stage: Stage) -> Path:
    return stage_dir(root, stage) / OUTPUT_DIR


def _write_json(path: Path, document: dict) -> None:
    write_text(path, json.dumps(document, indent=1, sort_keys=True, default=str))


def read_record(root: str | os.PathLike, stage: Stage | dict) -> dict | None:
    """The stage's ``stage.json``, or None if it never started (or the file is unreadable)."""
    path = stage_dir(root, stage) / RECORD_FILE
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def is_done(root: str | os.PathLike, stage: Stage) -> bool:
    record = read_record(root, stage)
    return record is not None and record.get("state") == "done"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def lock_owner(root: str | os.PathLike, stage: Stage | dict) -> dict | None:
    """Who holds the stage's lock, if a live process does (None for no lock or a stale one)."""
    path = stage_dir(root, stage) / LOCK_FILE
    try:
        owner = json.loads(path.read_text())
        age = time.time() - path.stat().st_mtime
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    if owner.get("host") == socket.gethostname():
        return owner if _process_alive(int(owner.get("pid", -1))) else None
    return owner if age < STALE_AFTER_S else None


def effective_state(root: str | os.PathLike, stage: Stage | dict) -> str:
    """``pending``, ``done``, ``failed``, ``running`` (a live process holds it) or ``interrupted``
    (a record says running but no live process holds the lock)."""
    record = read_record(root, stage)
    if record is None:
        return "running" if lock_owner(root, stage) else "pending"
    state = record.get("state", "pending")
    if state == "running" and lock_owner(root, stage) is None:
        return "interrupted"
    return state


class _Lock:
    """An exclusive lock file with a heartbeat thread (so other machines see it is alive)."""

    def __init__(self, root: Path, stage: Stage) -> None:
        self.root, self.stage = root, stage
        self.path = stage_dir(root, stage) / LOCK_FILE
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def acquire(self) -> bool:
        owner = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()})
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                if lock_owner(self.root, self.stage):
                    return False
                self.path.unlink(missing_ok=True)  # stale: its owner is gone
                continue
            with os.fdopen(fd, "w") as handle:
                handle.write(owner)
            self._thread = threading.Thread(target=self._beat, daemon=True)
            self._thread.start()
            return True
        return False

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            with contextlib.suppress(OSError):
                os.utime(self.path)

    def release(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1)
        self.path.unlink(missing_ok=True)


@dataclass
class StageContext:
    """What a stage function gets besides its config."""

    root: Path
    stage: Stage
    out: Path
    """The stage's ``output/`` folder (stage functions that cannot resume write via :meth:`staging`)."""
    inputs: dict[str, Path]
    """Role -> the input stage's ``output/`` folder."""
    input_results: dict[str, dict]
    """Role -> the input stage's ``result``."""
    device: str = "cpu"
    threads: int = 0
    """torch threads (0: torch's default)."""
    log: str = "none"
    """Tracker of the stage's training (``Resources.log``)."""

    @contextlib.contextmanager
    def staging(self):
        """A fresh ``staging/`` folder to write into; renamed to ``output/`` when the block ends
        without an error (a failed or killed attempt leaves no ``output/``)."""
        folder = self.out.parent / STAGING_DIR
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        yield folder
        shutil.rmtree(self.out, ignore_errors=True)
        os.replace(folder, self.out)


StageFunction = Callable[[StageContext], dict]


class _Log(io.TextIOBase):
    """The stage's log file as a text stream that flushes every write (a killed run keeps it)."""

    def __init__(self, handle) -> None:
        self.handle = handle

    def write(self, text: str) -> int:
        self.handle.write(text)
        self.handle.flush()
        return len(text)


def execute(
    root: str | os.PathLike,
    stage: Stage,
    function: StageFunction,
    inputs: dict[str, Stage],
    device: str = "cpu",
    threads: int = 0,
    log: str = "none",
) -> dict:
    """Run one stage unless it is done; returns its record (``state`` done or failed, or
    ``busy`` when another live process holds it). ``inputs`` maps each role of ``stage.inputs``
    to its stage. A KeyboardInterrupt is recorded as
    ``interrupted`` and raised again; any other error is recorded with its traceback in the log."""
    root = Path(root)
    record = read_record(root, stage)
    if record is not None and record.get("state") == "done":
        return record
    folder = stage_dir(root, stage)
    folder.mkdir(parents=True, exist_ok=True)
    lock = _Lock(root, stage)
    if not lock.acquire():
        return {**stage.to_dict(), "state": "busy"}
    try:
        record = read_record(root, stage) or {}
        if record.get("state") == "done":  # finished by another process meanwhile
            return record
        record = {
            **stage.to_dict(),
            "state": "running",
            "attempts": int(record.get("attempts", 0)) + 1,
            "seconds": float(record.get("seconds", 0.0)),
            "started": time.time(),
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "error": None,
        }
        _write_json(folder / RECORD_FILE, record)
        paths = {role: output_dir(root, inputs[role]) for role in stage.inputs}
        results = {role: (read_record(root, inputs[role]) or {}).get("result") or {} for role in stage.inputs}
        context = StageContext(root, stage, folder / OUTPUT_DIR, paths, results, device, threads, log)
        start = time.perf_counter()
        with open(folder / LOG_FILE, "a") as log:
            log.write(f"--- attempt {record['attempts']} on {record['host']} (pid {record['pid']}) at {time.ctime()}\n")
            stream = _Log(log)
            try:
                # A tracked run is named after the stage, grouped by the study folder, tagged by kind.
                labels = labelled_runs(name=stage.name, group=root.name, tags=(stage.kind,))
                with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream), labels:
                    result = function(context)
            except KeyboardInterrupt:
                log.write("interrupted\n")
                record.update(state="interrupted", seconds=record["seconds"] + time.perf_counter() - start)
                _write_json(folder / RECORD_FILE, record)
                raise
            except Exception as error:  # a failed stage is recorded; the study goes on without it
                log.write(traceback.format_exc())
                record.update(
                    state="failed",
                    error=f"{type(error).__name__}: {error}",
                    seconds=record["seconds"] + time.perf_counter() - start,
                    finished=time.time(),
                )
                _write_json(folder / RECORD_FILE, record)
                return record
        fingerprint = output_fingerprint(context.out) if context.out.is_dir() else None
        record.update(
            state="done",
            result=result,
            fingerprint=fingerprint,
            seconds=record["seconds"] + time.perf_counter() - start,
            finished=time.time(),
        )
        _write_json(folder / RECORD_FILE, record)
        return record
    finally:
        lock.release()


def log_path(root: str | os.PathLike, stage: Stage | dict) -> Path:
    return stage_dir(root, stage) / LOG_FILE
