"""Stop signals: how SIGINT/SIGTERM end a run, one way for every command, script and stage.

- Inside a training loop (:class:`StopRequests`), the first signal only sets a flag: the loop
  finishes its step, saves its checkpoint and raises :class:`Stopped`. A second Ctrl-C
  interrupts at once.
- Everywhere else (:func:`raise_on_signals`, installed by ``latent-gym`` and the scripts around
  the whole run), a signal raises :class:`Stopped` where the program is, as Ctrl-C raises
  KeyboardInterrupt: ``finally`` blocks run, files being written are abandoned whole.

``Stopped`` is a KeyboardInterrupt, so an ``except Exception`` never swallows it: a stopped
stage ends a multi-stage run (train-policy's pretraining, the demo's pipeline, a study's chain,
PPO after cloning) before anything downstream of it starts. :func:`run_until_stopped` turns it
into one line on stderr and the exit status 128 + the signal's number.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
RESUME_ADVICE = "rerun the same command to resume"


class Stopped(KeyboardInterrupt):
    """A stop signal ended the run; what finished (and the stopped loop's checkpoint) is kept."""

    def __init__(self, signal_name: str = "SIGINT", what: str = ""):
        super().__init__(signal_name, what)  # both in args, so it pickles across processes
        self.signal_name, self.what = signal_name, what

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, as a shell reports a process ended by that signal."""
        return 128 + int(getattr(signal, self.signal_name, signal.SIGINT))

    def __str__(self) -> str:
        where = f"{self.what} stopped" if self.what else "stopped"
        kept = "its checkpoint is kept" if self.what else "finished work is kept"
        return f"{where} by {self.signal_name} ({kept}; {RESUME_ADVICE})"


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class StopRequests:
    """Turns the first SIGINT/SIGTERM into a flag so a loop can checkpoint before it stops;
    a second Ctrl-C interrupts at once. Handlers are restored on exit."""

    def __init__(self):
        self.signal_name: str | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame):
        self.signal_name = signal.Signals(signum).name
        signal.signal(signal.SIGINT, _raise_stopped)

    def stop(self, what: str) -> Stopped:
        """The exception a loop raises once it has saved its checkpoint."""
        return Stopped(self.signal_name or "SIGTERM", what)

    def __enter__(self) -> StopRequests:
        if _in_main_thread():
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)


def _raise_stopped(signum, frame):
    raise Stopped(signal.Signals(signum).name)


@contextlib.contextmanager
def raise_on_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Stopped` inside the block (a no-op off the main thread)."""
    if not _in_main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, _raise_stopped) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def run_until_stopped(prog: str, run: Callable[[], object]) -> int:
    """The exit status of ``run()``: the int it returns (a command's status), else 0 (a script's
    result); a stop signal ends it with one line on stderr and 128 + the signal's number."""
    try:
        with raise_on_signals():
            status = run()
        return status if isinstance(status, int) and not isinstance(status, bool) else 0
    except Stopped as stop:
        print(f"{prog}: {stop}", file=sys.stderr, flush=True)
        return stop.exit_status
    except KeyboardInterrupt:  # raised by code that handles SIGINT itself
        print(f"{prog}: stopped by SIGINT ({RESUME_ADVICE})", file=sys.stderr, flush=True)
        return 128 + int(signal.SIGINT)
