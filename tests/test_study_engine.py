"""A study survives its workers (issue 35): the engine's reruns and stops on toy jobs (no
PETSc, fast), then a real study whose worker is killed and one stopped by a group signal."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from engine_jobs import sleep_marked, square_or_die, wait_for
from test_robustness import LDPM, SMALL

from ldpm_implicit import study_engine
from ldpm_implicit.study_engine import WorkerDied, run_jobs

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").exists(),
                                reason="needs Linux /proc")


def test_a_killed_worker_costs_one_rerun_of_its_job_and_no_other(tmp_path):
    got, retried = {}, []
    jobs = [(k, str(tmp_path / "m3") if k == 3 else None) for k in range(6)]
    run_jobs(square_or_die, jobs, 2, lambda j, r: got.__setitem__(j[0], r),
             on_retry=lambda j, why: retried.append((j[0], why)))
    assert got == {k: k * k for k in range(6)}
    assert retried == [(3, "its worker process died (killed by SIGKILL)")]


def test_a_job_whose_worker_always_dies_is_reported_after_one_rerun():
    got, retried = {}, []
    run_jobs(square_or_die, [(1, None), (2, "always"), (3, None)], 2,
             lambda j, r: got.__setitem__(j[0], r),
             on_retry=lambda j, why: retried.append(j[0]))
    assert got[1] == 1 and got[3] == 9
    assert isinstance(got[2], WorkerDied) and "SIGKILL" in str(got[2])
    assert retried == [2] * study_engine.RETRIES


@pytest.fixture
def ctrl_c():
    """SIGINT raising KeyboardInterrupt in this process, as Python sets it up in a terminal:
    a suite started in the background (``cmd &`` without job control) inherits SIGINT
    ignored, and the test's own stop was lost there (DID NOT RAISE, after both 60 s jobs)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_stop_ends_busy_workers_within_the_grace_and_reports_them(tmp_path, ctrl_c):
    got, sent = {}, []
    marks = [str(tmp_path / f"m{k}") for k in range(3)]

    def stop_once_both_run():             # on what the workers did, not on a clock
        if wait_for(marks[:2]):
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=stop_once_both_run, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        # two jobs of 60 s (a worker's SIGINT ends its sleep: no answer, reported stopped)
        run_jobs(sleep_marked, [(60.0, m) for m in marks], 2,
                 lambda j, r: got.__setitem__(len(got), r), stopped=lambda j: "stopped")
    assert sent and time.monotonic() - sent[0] < study_engine.GRACE_S + 2.0
    assert list(got.values()) == ["stopped", "stopped"]       # the third never started
    assert not os.path.exists(marks[2])


def _study(tmp_path: Path, seeds: str = "[1, 2]") -> Path:
    (tmp_path / "fam_a.toml").write_text(SMALL.format(width=30.0).split("[loading]")[0])
    study = tmp_path / "s.toml"
    study.write_text(f'families = ["a"]\nseeds = {seeds}\nprefix = "fam_"\nprocesses = 2\n'
                     '[overrides.loading]\nkind = "tension"\nplatens = "bonded"\n'
                     '[overrides.solver]\ncontrol = "dissipation_secant"\n')
    return study


def _workers(pid: int) -> list[int]:
    """The study's worker processes (not multiprocessing's resource tracker)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        for c in (task / "children").read_text().split():
            try:
                cmd = Path(f"/proc/{c}/cmdline").read_bytes()
            except OSError:
                continue
            if b"spawn_main" in cmd:
                out.append(int(c))
    return out


def test_a_study_whose_worker_is_killed_finishes_every_specimen(tmp_path):
    study, out = _study(tmp_path), tmp_path / "o"
    p = subprocess.Popen(LDPM + ["study", str(study), "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    curve = out / "a" / "seed_1" / "curve.csv"
    while not (curve.exists() and curve.read_text().count("\n") > 5):
        assert p.poll() is None and time.monotonic() - t0 < 120, p.communicate()
        time.sleep(0.02)
    victim = _workers(p.pid)[0]
    os.kill(victim, signal.SIGKILL)
    stdout, stderr = p.communicate(timeout=240)
    assert p.returncode == 0, stderr[-2000:]
    assert "1 failed" not in stdout and "2 specimens run" in stdout
    assert "died (killed by SIGKILL); running it again" in stdout
    assert "Traceback" not in stderr
    for seed in (1, 2):
        s = (out / "a" / f"seed_{seed}" / "summary.json").read_text()
        assert '"status": "finished"' in s


@pytest.mark.parametrize("sig,after", [(signal.SIGINT, 0.3), (signal.SIGTERM, 0.05)],
                         ids=["int_0.3s", "term_0.05s"])
def test_a_group_signal_ends_a_study_within_seconds_without_tracebacks(tmp_path, sig, after):
    """The batch system's stop (the whole process group) at the moments where the study or
    its workers are starting or importing (a stop mid-run: test_robustness): exit 4 (or
    -signal before the handler is installed) within 10 s, no traceback; the next study
    finishes what was left."""
    study, out = _study(tmp_path), tmp_path / "o"
    p = subprocess.Popen(LDPM + ["study", str(study), "-o", str(out), "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    time.sleep(after)
    t0 = time.monotonic()
    os.killpg(p.pid, sig)
    stdout, stderr = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 10.0
    assert p.returncode in (4, -sig), (p.returncode, stderr[-2000:])
    assert "Traceback" not in stderr, stderr[-3000:]
    r = subprocess.run(LDPM + ["study", str(study), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
