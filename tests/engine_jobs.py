"""Toy jobs for the study engine's tests, in a module of their own: a worker imports it to
unpickle them, so it must be light (no PETSc)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def square_or_die(job):
    """``(x, marker)``: x squared; first dies by SIGKILL while ``marker`` does not exist
    (creating it, so that the rerun lives), or always when ``marker`` is "always"."""
    x, marker = job
    if marker == "always" or (marker and not os.path.exists(marker)):
        if marker != "always":
            Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def square_or_die_after(job):
    """``(x, marker, seconds)``: square_or_die((x, marker)) after a sleep of ``seconds``."""
    x, marker, seconds = job
    time.sleep(seconds)
    return square_or_die((x, marker))


def sleep_marked(job) -> float:
    """``(seconds, marker)``: touches ``marker`` (it has started), then sleeps."""
    seconds, marker = job
    Path(marker).touch()
    time.sleep(seconds)
    return seconds


def wait_for(paths, timeout_s: float = 120.0) -> bool:
    """True once every path exists (polled), False after ``timeout_s``: a test's wait on
    what its jobs did, not on how fast the machine is."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if all(os.path.exists(p) for p in paths):
            return True
        time.sleep(0.02)
    return False


def stop_turned_into_an_error(job) -> None:
    """A stop that lands in an import numpy turns into an ImportError: the worker's own
    SIGINT (its study's stop), raised again as another error."""
    try:
        signal.raise_signal(signal.SIGINT)
    except KeyboardInterrupt as exc:
        raise ImportError("numpy: the C extensions failed to load") from exc


def blocked_stop_signals(job) -> list[int]:
    """The stop signals the worker's thread has blocked (after a moment, so that each job
    of a batch gets a worker of its own)."""
    time.sleep(0.3)
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return sorted(int(s) for s in blocked & {signal.SIGINT, signal.SIGTERM})
