"""Where a stop signal lands badly: inside an ``exec`` of a string (dataclasses make their
methods so, at import), in a callback whose errors Python only prints, in a study's worker
that turns it into another error. Each is made to happen on purpose here (a timer, a
weakref's callback, a job); the group signal at random moments is test_study_engine's."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from engine_jobs import blocked_stop_signals, stop_turned_into_an_error
from support import SMALL_TOML

from ldpm_implicit.study_engine import WorkerDied, run_jobs

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="POSIX signals")

ROOT = Path(__file__).resolve().parents[1]

IN_EXEC = """
import signal, sys
from ldpm_implicit import cli
signal.signal(signal.SIGALRM, cli._stop)
signal.setitimer(signal.ITIMER_REAL, 0.05)
try:
    exec("while True: pass")
except KeyboardInterrupt:
    sys.exit(4)
"""

IN_A_CALLBACK = """
import signal, sys, time, weakref
from ldpm_implicit import cli
signal.signal(signal.SIGTERM, cli._stop)
sys.unraisablehook = cli._stop_swallowed(sys.unraisablehook)
class Owner:
    pass
owner = Owner()
ref = weakref.ref(owner, lambda r: signal.raise_signal(signal.SIGTERM))
try:
    del owner                  # the callback takes the stop; Python prints and drops it
    time.sleep(10.0)
    sys.exit(0)
except KeyboardInterrupt:
    sys.exit(4)
"""


IN_THE_OUTPUTS = """
import os, signal, sys
from ldpm_implicit import path_run
from ldpm_implicit.cli import main
written = path_run.finish_outputs
def stopped_midway(*args):
    os.kill(os.getpid(), signal.SIGTERM)       # the run's steps are done; its files are not
    written(*args)
path_run.finish_outputs = stopped_midway
sys.exit(main(["run", "case.toml", "-o", "out", "-q"], exiting=True))
"""


FIRST_START = """
import signal, sys
from multiprocessing.context import SpawnProcess
from ldpm_implicit.study_engine import run_jobs
from engine_jobs import blocked_stop_signals
if __name__ == "__main__":
    masks, real = [], SpawnProcess.start
    def start(self):           # the parent's mask as the engine's start leaves it
        real(self)
        masks.append(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))
    SpawnProcess.start = start
    run_jobs(blocked_stop_signals, [1], 1, lambda job, result: None)
    print(masks[0])
"""


def _as_module(tmp_path: Path, text: str) -> subprocess.CompletedProcess:
    """``python -m`` (as the tests' and a batch script's ``python -m ldpm_implicit.cli``):
    the way of starting Python whose exit a plain KeyboardInterrupt in an exec overrides."""
    (tmp_path / "landing.py").write_text(text)
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'tests'}"}
    return subprocess.run([sys.executable, "-m", "landing"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)


def test_a_stop_inside_an_exec_ends_python_m_with_the_exit_code_not_sigint(tmp_path):
    r = _as_module(tmp_path, IN_EXEC)
    assert r.returncode == 4, (r.returncode, r.stderr)


def test_a_stop_a_callback_swallowed_is_taken_again_not_lost(tmp_path):
    t0 = time.monotonic()
    r = _as_module(tmp_path, IN_A_CALLBACK)
    assert r.returncode == 4, (r.returncode, r.stderr)
    assert time.monotonic() - t0 < 5.0     # Python's start and 50 ms, not the 10 s sleep
    assert "Exception ignored" not in r.stderr, r.stderr


def test_a_stop_while_a_finished_run_writes_its_outputs_leaves_them_whole(tmp_path):
    (tmp_path / "case.toml").write_text(SMALL_TOML + '[solver]\nscheme = "implex"\n'
                                        'control = "indirect"\n')
    r = _as_module(tmp_path, IN_THE_OUTPUTS)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "finished"
    assert (tmp_path / "out" / "checkpoint.pkl").exists()
    assert (tmp_path / "out" / "curve.png").exists()


def test_a_worker_whose_job_turns_the_stop_into_an_error_ends_without_traceback(capfd):
    got = {}
    run_jobs(stop_turned_into_an_error, [1], 1, got.__setitem__)
    assert isinstance(got[1], WorkerDied)             # no answer: the engine's to report
    assert "Traceback" not in capfd.readouterr().err


def test_a_stop_while_the_first_worker_starts_stays_pending_not_discarded(tmp_path):
    """In a new process (multiprocessing's resource tracker not yet running: it starts with
    the first worker and unblocked the signals the engine had blocked, while ignored)."""
    r = _as_module(tmp_path, FIRST_START)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "[2, 15]"    # SIGINT, SIGTERM still blocked


def test_every_worker_takes_its_stop_not_only_the_first():
    got = {}
    run_jobs(blocked_stop_signals, [1, 2, 3], 3, got.__setitem__)
    assert got == {1: [], 2: [], 3: []}     # workers started while the engine blocks them

