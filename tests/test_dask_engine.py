"""A study on a real Dask cluster (issue 34): a distributed.LocalCluster of two worker
processes, no mock. Toy jobs first (fast, no PETSc), then a small study through the
cluster against the local engine's table, and one whose worker is killed mid-specimen."""

from __future__ import annotations

import csv
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from engine_jobs import square_or_die, square_or_die_after
from test_study_engine import _study

from ldpm_implicit.dask_engine import _executing, run_jobs_dask
from ldpm_implicit.studies import study
from ldpm_implicit.study_engine import WorkerDied

distributed = pytest.importorskip("distributed")
# the module's cluster and local study are made once, on one worker (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("dask_cluster")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    # the workers' temporary folders under pytest's: a worker killed mid-specimen cannot
    # remove its own (each run of the suite left one in /tmp)
    scratch = str(tmp_path_factory.mktemp("worker_tmp"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", env={"TMPDIR": scratch}) as c:
        yield c


@pytest.fixture
def client(cluster):
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def _workers_back(cluster, client, n: int, timeout_s: float = 60.0) -> None:
    """Wait for the nannies to have restarted the workers a test's jobs killed (each nanny's
    process alive, n workers at the scheduler): closing a cluster while a nanny is between a
    death and the restart fails in distributed's teardown ("can only join a started
    process"), a failure of the test's cluster, not of the engine."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        nannies = list(cluster.workers.values())
        if (len(nannies) >= n and all(getattr(w, "pid", None) for w in nannies)
                and len(client.scheduler_info()["workers"]) >= n):
            return
        time.sleep(0.1)
    raise AssertionError(f"the cluster's {n} workers were not back in {timeout_s:g} s")


def test_a_job_whose_worker_is_killed_runs_again_on_the_cluster(client, tmp_path):
    got, retried = {}, []
    jobs = [(k, str(tmp_path / "m2") if k == 2 else None) for k in range(5)]
    run_jobs_dask(square_or_die, jobs, client, lambda j, r: got.__setitem__(j[0], r),
                  on_retry=lambda j, why: retried.append((j[0], why)))
    assert got == {k: k * k for k in range(5)}
    # the job that killed its worker, and any that waited on that worker
    assert 2 in dict(retried)
    assert all(why == "a worker it was given to died (1 time); the scheduler gave it to "
               "another" for _, why in retried)


def test_a_job_that_kills_every_worker_is_reported_not_raised():
    # a cluster of its own whose scheduler gives up after one death (the default, 3, and the
    # engine's run alone after it took 8 worker restarts, 32 s of the suite)
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=":0") as own, \
            distributed.Client(own, set_as_default=False) as c:
        got = {}
        run_jobs_dask(square_or_die, [(1, None), (2, "always"), (3, None)], c,
                      lambda j, r: got.__setitem__(j[0], r))
        _workers_back(own, c, 2)
    assert got[1] == 1 and got[3] == 9
    assert isinstance(got[2], WorkerDied) and "allowed-failures" in str(got[2])


def test_a_job_beside_one_that_kills_its_worker_is_not_reported_dead():
    # one worker, two threads: job 3 runs beside job 2 at each of job 2's deaths, which
    # Dask counts against both; the engine runs job 3 again alone
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=":0") as one, \
            distributed.Client(one, set_as_default=False) as c:
        got, retried = {}, []
        run_jobs_dask(square_or_die_after, [(2, "always", 0.0), (3, None, 3.0)], c,
                      lambda j, r: got.__setitem__(j[0], r),
                      on_retry=lambda j, why: retried.append((j[0], why)))
        _workers_back(one, c, 1)
    assert got[3] == 9
    assert isinstance(got[2], WorkerDied)
    assert (3, "the scheduler gave up on it after workers it was given to died; it ran "
               "again alone") in retried


def _busy_workers(client, timeout_s: float) -> list:
    """The workers running a task, once one is (polled); [] after ``timeout_s``."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        busy = [w for w, keys in client.run(_executing).items() if keys]
        if busy:
            return busy
        time.sleep(0.05)
    return []


def _table(out: Path) -> list[dict]:
    """study.csv and specimens.csv's rows without the wall-time column (a machine's)."""
    rows = list(csv.DictReader((out / "study.csv").open()))
    for r in csv.DictReader((out / "specimens.csv").open()):
        r.pop("wall_time_s")
        rows.append(r)
    return rows


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("local")
    spec = _study(d, "[1, 2, 3]")
    study(spec, d / "o")
    return spec, _table(d / "o")


def test_a_study_on_the_cluster_writes_the_local_engines_table(local_study, cluster,
                                                                 tmp_path):
    spec, table = local_study
    res = study(spec, tmp_path / "o", scheduler=cluster.scheduler_address)
    assert (res.ran, res.skipped, res.failed) == (3, 0, [])
    assert _table(tmp_path / "o") == table
    # every file a run writes came back to the client (no shared folder needed)
    for name in ("curve.csv", "summary.json", "checkpoint.pkl", "cracks.png", "facets.pvd"):
        assert (tmp_path / "o" / "a" / "seed_2" / name).is_file(), name
    assert list((tmp_path / "o" / "a" / "seed_2" / "series").glob("*.vtu"))
    again = study(spec, tmp_path / "o", scheduler=cluster.scheduler_address)
    assert (again.ran, again.skipped) == (0, 3)           # resumed: nothing to run


def test_a_worker_killed_mid_study_leaves_the_table_unchanged(local_study, cluster,
                                                              client, tmp_path):
    spec, table = local_study
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker():
        busy = _busy_workers(client, 60.0)
        if busy:
            time.sleep(0.5)                  # inside its specimen (PETSc started)
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])

    killer = threading.Thread(target=kill_a_busy_worker)
    killer.start()
    res = study(spec, tmp_path / "o", scheduler=cluster.scheduler_address)
    killer.join()
    assert killed, "no worker was seen running a specimen"
    assert (res.ran, res.failed) == (3, [])
    assert _table(tmp_path / "o") == table


def test_a_scheduler_that_is_not_there_is_a_one_line_error(tmp_path, capsys):
    from ldpm_implicit.cli import main

    spec = _study(tmp_path)
    assert main(["study", str(spec), "-o", str(tmp_path / "o"),
                 "--scheduler-file", str(tmp_path / "none.json")]) == 2
    assert main(["study", str(spec), "-o", str(tmp_path / "o"), "--scheduler", "node1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "no such file" in err[0] and "tcp://HOST:PORT" in err[1]


def test_a_stopped_study_on_the_cluster_exits_4_and_the_next_one_finishes(local_study,
                                                                         cluster, tmp_path):
    import subprocess

    from test_robustness import LDPM

    spec, table = local_study
    cmd = LDPM + ["study", str(spec), "-o", str(tmp_path / "o"), "--scheduler",
                  cluster.scheduler_address]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # until a specimen runs on a worker (not a clock's guess; a worker the test before
    # killed may still be restarting, so no wait for both)
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        _busy_workers(client, 120.0)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 4, stderr[-2000:]
    assert "Traceback" not in stderr
    r = subprocess.run(cmd + ["-q"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    assert _table(tmp_path / "o") == table
