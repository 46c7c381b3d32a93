"""Where stages run: in this process, in a local process pool, or as Ray tasks.

One scheduler (:func:`run_stages`) walks the stage graph for every backend: a stage is submitted
once all its inputs are done; a failed stage blocks what depends on it and nothing else; a
stage another process holds (a second shard on the same folder) is retried until that process
finishes it. A backend only has to ``submit`` a stage and ``wait`` for finished ones.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from pathlib import Path

from latent_gym.config_checks import is_int
from latent_gym.study.cache import execute, is_done
from latent_gym.study.plan import Stage
from latent_gym.study.spec import Resources

BACKENDS = ("local", "ray")
BUSY_RETRY_S = 5.0
RAY_INSTALL_HINT = "pip install 'latent-gym[distributed]'"


def execute_payload(root: str, stage: dict, inputs: dict[str, dict], device: str, threads: int, log: str = "none") -> dict:
    """Run one stage from plain data (what a worker process or a Ray task receives); a stop
    signal raises :class:`~latent_gym.stops.Stopped` there, as in the parent."""
    from latent_gym.stops import raise_on_signals
    from latent_gym.study.stages import STAGE_FUNCTIONS

    stage_obj = Stage.from_dict(stage)
    with raise_on_signals():
        return execute(
            root,
            stage_obj,
            STAGE_FUNCTIONS[stage_obj.kind],
            {role: Stage.from_dict(value) for role, value in inputs.items()},
            device=device,
            threads=threads,
            log=log,
        )


class SequentialBackend:
    """Every stage in this process, one after another (the default)."""

    name = "local"

    def __init__(self, threads: int = 0) -> None:
        self.threads = threads
        """torch threads per stage; 0: the stage kind's ``num_cpus``."""
        self._done: list[tuple[object, dict]] = []

    def capacity(self, running: int) -> bool:
        return running == 0

    def submit(self, root: str, stage: Stage, inputs: dict[str, Stage], resources: Resources) -> object:
        from latent_gym.study.stages import STAGE_FUNCTIONS

        handle = object()
        threads = self.threads or resources.threads
        record = execute(root, stage, STAGE_FUNCTIONS[stage.kind], inputs, resources.device, threads, resources.log)
        self._done.append((handle, record))
        return handle

    def wait(self, handles: list, timeout: float) -> list[tuple[object, dict]]:
        done, self._done = self._done, []
        return done

    def stop(self) -> None:
        pass  # the stage ran in this process and has stopped already

    def close(self) -> None:
        pass


class PoolBackend:
    """``workers`` spawned processes; each stage gets ``threads`` torch threads (0: its kind's ``num_cpus``)."""

    name = "local"

    def __init__(self, workers: int, threads: int = 0) -> None:
        self.workers = workers
        self.threads = threads
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def capacity(self, running: int) -> bool:
        return running < self.workers

    def submit(self, root: str, stage: Stage, inputs: dict[str, Stage], resources: Resources) -> Future:
        payload = {role: value.to_dict() for role, value in inputs.items()}
        threads = self.threads or resources.threads
        return self.pool.submit(execute_payload, root, stage.to_dict(), payload, resources.device, threads, resources.log)

    def wait(self, handles: list[Future], timeout: float) -> list[tuple[Future, dict]]:
        done, _ = wait_futures(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return [(future, _future_record(future)) for future in done]

    def stop(self) -> None:
        """Pass a stop on to the workers (a signal sent to this process alone does not reach them):
        SIGTERM, which a training stage turns into a checkpoint, where a second SIGINT would not."""
        for process in list(getattr(self.pool, "_processes", {}).values()):  # the executor keeps no public list
            if process.is_alive():
                os.kill(process.pid, signal.SIGTERM)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


def _future_record(future: Future) -> dict:
    error = future.exception()
    if error is None:
        return future.result()
    if isinstance(error, KeyboardInterrupt):
        raise error
    return {"state": "failed", "error": f"{type(error).__name__}: {error}"}


def import_ray():
    """``ray``, or an ImportError that says how to install it."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(f"--backend ray needs Ray, which is not installed: {RAY_INSTALL_HINT} ({error})") from None
    return ray


class RayBackend:
    """Each stage a Ray task with its kind's ``[resources]`` (CPUs, GPUs); ``address`` as
    ``ray.init`` takes it (None: the running instance, or a new local one). The study folder must
    be on storage every node sees at the same path."""

    name = "ray"

    def __init__(self, address: str | None = None) -> None:
        ray = import_ray()
        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        self.remote = ray.remote(execute_payload)
        self._submitted: list = []

    def capacity(self, running: int) -> bool:
        return True  # Ray queues tasks until their resources are free

    def submit(self, root: str, stage: Stage, inputs: dict[str, Stage], resources: Resources):
        payload = {role: value.to_dict() for role, value in inputs.items()}
        threads = resources.threads
        task = self.remote.options(num_cpus=resources.num_cpus, num_gpus=resources.num_gpus, max_retries=0)
        ref = task.remote(root, stage.to_dict(), payload, resources.device, threads, resources.log)
        self._submitted.append(ref)
        return ref

    def wait(self, handles: list, timeout: float) -> list[tuple[object, dict]]:
        ready, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        finished = []
        for ref in ready:
            try:
                finished.append((ref, self.ray.get(ref)))
            except self.ray.exceptions.RayError as error:
                finished.append((ref, {"state": "failed", "error": f"{type(error).__name__}: {error}"}))
        return finished

    def stop(self) -> None:
        """Cancel the tasks still running (Ray interrupts them; their stages record ``interrupted``)."""
        for ref in self._submitted:
            self.ray.cancel(ref)

    def close(self) -> None:
        pass


def check_backend(name: str, workers: int = 1, address: str | None = None, threads: int = 0) -> None:
    """Raise ValueError, naming the flag, for arguments :func:`make_backend` cannot build a backend from."""
    if name not in BACKENDS:
        raise ValueError(f"--backend must be one of {list(BACKENDS)}, got {name!r}")
    if name != "ray" and address is not None:
        raise ValueError(f"--address {address!r} is for --backend ray")
    if not is_int(workers, 1):
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    if not is_int(threads, 0):
        raise ValueError(f"--threads must be an integer >= 0, got {threads!r}")


def make_backend(name: str, workers: int = 1, address: str | None = None, threads: int = 0):
    """The backend called ``name``; ``threads`` torch threads per local stage (0: the stage kind's
    ``[resources] num_cpus``, as Ray stages take)."""
    check_backend(name, workers, address, threads)
    if name == "ray":
        return RayBackend(address)
    return SequentialBackend(threads) if workers == 1 else PoolBackend(workers, threads)


def run_stages(
    root: str | Path,
    stages: list[Stage],
    backend,
    resources: dict[str, Resources],
    log: Callable[[str], None] = print,
    progress: Callable[[Stage, dict], str] | None = None,
) -> dict[str, str]:
    """Run ``stages`` (dependencies first; all of a stage's inputs among them) to completion;
    returns key -> final state (done, failed or blocked). ``progress(stage, record)``, called as
    each stage ends, returns text for its ``[done k/n, ...]`` line (an ETA)."""
    root = str(Path(root).resolve())
    by_key = {stage.key: stage for stage in stages}
    states = {stage.key: "done" for stage in stages if is_done(root, stage)}
    pending = [stage for stage in stages if stage.key not in states]
    running: dict[object, Stage] = {}
    retry_at: dict[str, float] = {}
    total, finished = len(stages), len(states)
    if finished:
        log(f"{finished}/{total} stages already done")
    while pending or running:
        for stage in list(pending):
            inputs = [states.get(key) for key in stage.inputs.values()]
            if any(state in ("failed", "blocked") for state in inputs):
                states[stage.key] = "blocked"
                pending.remove(stage)
                log(f"[blocked] {stage.name}: an input stage failed")
                continue
            ready = all(state == "done" for state in inputs) and time.time() >= retry_at.get(stage.key, 0.0)
            if ready and backend.capacity(len(running)):
                log(f"[start] {stage.name} ({stage.kind} {stage.key})")
                handle = backend.submit(
                    root, stage, {role: by_key[key] for role, key in stage.inputs.items()}, resources[stage.kind]
                )
                running[handle] = stage
                pending.remove(stage)
        if not running:
            if pending:
                time.sleep(min(BUSY_RETRY_S, max(0.05, min(retry_at.values(), default=0.0) - time.time())))
            continue
        for handle, record in backend.wait(list(running), timeout=1.0):
            stage = running.pop(handle)
            state = record.get("state")
            if state == "busy":  # another process runs it: wait for that one
                retry_at[stage.key] = time.time() + BUSY_RETRY_S
                pending.append(stage)
                continue
            states[stage.key] = "done" if state == "done" else "failed"
            finished += 1
            seconds = record.get("seconds")
            took = f" in {seconds:.1f} s" if isinstance(seconds, (int, float)) else ""
            eta = f", {progress(stage, record)}" if progress is not None else ""
            if state == "done":
                log(f"[done {finished}/{total}{eta}] {stage.name}{took}")
            else:
                log(
                    f"[failed {finished}/{total}{eta}] {stage.name}: {record.get('error')} "
                    f"(log: stages/{stage.kind}/{stage.key}/log.txt)"
                )
    return states
