"""Stop signals sent from inside a run, at a chosen call of one of its functions."""

from __future__ import annotations

import os
import signal


def signal_at_call(monkeypatch, owner, name: str, call: int, signum: int = signal.SIGTERM) -> list[int]:
    """Replace ``owner.name`` by a wrapper that sends ``signum`` to this process at its ``call``-th
    call (counted from 1), before running it; returns the list that counts the calls. The handler
    runs at once (the main thread), so a training loop sees the stop right after that step."""
    real, calls = getattr(owner, name), []

    def wrapper(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            os.kill(os.getpid(), signum)
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapper)
    return calls
