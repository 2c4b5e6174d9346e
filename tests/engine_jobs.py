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


def sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds
