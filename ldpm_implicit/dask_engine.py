"""A study's jobs on a Dask cluster (``distributed``): a scheduler and workers started by
hand, by dask-jobqueue on SLURM/PBS, or a ``LocalCluster``; this process is its client.

Like study_engine.run_jobs, the engine knows nothing of specimens: ``fn(job)`` runs on a
worker and its return comes back here, where ``report(job, result)`` takes it as each job
ends (results are gathered one at a time and released, so the client holds one at once).
A worker that dies mid-job: the scheduler runs the job again on another worker, up to its
``distributed.scheduler.allowed-failures`` (default 3). The scheduler counts a death against
every job the worker held, queued ones too, so a job that kills each worker it is given can
take a job waiting behind it down with it: a job the scheduler gave up on is therefore run
once more alone, after the others, and only if it kills its worker then is it reported as a
WorkerDied. A stop (Ctrl-C) cancels what is queued and reports the running jobs as
``stopped(job)``: a task running on a worker cannot be interrupted (it runs in a worker's
thread, which no signal reaches), so its progress is lost, unlike the local engine's.
"""

from __future__ import annotations

import functools
import hashlib
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import CaseError
from .study_engine import WorkerDied

ADDRESS = re.compile(r"(\w+://)?(\[[0-9a-fA-F:.]+\]|[^\s:/\[\]]+):\d{1,5}")  # [proto://]host:port
CONNECT_TIMEOUT_S = 10.0     # a scheduler that does not answer in this time: an input error


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """This process's ldpm_implicit: its version and a digest of its sources as they were
    when first asked (a worker started before the code changed keeps the old digest)."""
    from . import __version__

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        digest.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return f"{__version__} ({digest.hexdigest()[:12]})"


def connect(scheduler: str | None = None, scheduler_file: str | None = None):
    """A client of the running scheduler at ``scheduler`` (tcp://HOST:PORT) or named in
    ``scheduler_file``, its workers checked to run this version of ldpm_implicit. Waits
    (saying so) while the cluster has no worker yet."""
    try:
        from distributed import Client
    except ImportError:
        raise CaseError("--scheduler: needs the cluster extra (pip install "
                        "'ldpm_implicit[cluster]': distributed)") from None
    where = scheduler if scheduler else f"the scheduler file {scheduler_file}"
    field = "--scheduler" if scheduler else "--scheduler-file"
    if scheduler is not None and not ADDRESS.fullmatch(scheduler):
        raise CaseError(f"--scheduler = {scheduler!r}: must be a scheduler's address, "
                        "tcp://HOST:PORT (as `dask scheduler` prints it)")
    if scheduler_file is not None and not Path(scheduler_file).is_file():
        raise CaseError(f"--scheduler-file: {scheduler_file}: no such file (it is written by "
                        "`dask scheduler --scheduler-file FILE`, started first)")
    try:
        client = Client(scheduler, scheduler_file=scheduler_file, timeout=CONNECT_TIMEOUT_S,
                        set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise CaseError(f"{field}: no Dask scheduler answered at {where} within "
                        f"{CONNECT_TIMEOUT_S:.0f} s ({type(exc).__name__}: {exc})") from None
    try:
        if not client.scheduler_info().get("workers"):
            print(f"study: waiting for a worker to join {where}", file=sys.stderr)
            client.wait_for_workers(1)
        try:
            versions = client.run(code_version)
        except ImportError as exc:
            raise CaseError(f"{field}: a worker of {where} cannot import ldpm_implicit "
                            f"({exc}); install the same version there") from None
        other = {w: v for w, v in versions.items() if v != code_version()}
        if other:
            w, v = next(iter(other.items()))
            raise CaseError(f"{field}: worker {w} runs ldpm_implicit {v}, this client "
                            f"{code_version()}: one code in a study (restart workers started "
                            "before the code changed)")
    except BaseException:
        client.close()
        raise
    return client


def _executing(dask_worker) -> list:
    """On a worker: the keys of the tasks it is running (not those waiting there)."""
    return [k for k, ts in dask_worker.state.tasks.items() if ts.state == "executing"]


def _suspicious(dask_scheduler, key) -> int:
    ts = dask_scheduler.tasks.get(key)
    return 0 if ts is None else ts.suspicious


def _deaths(client, key) -> int:
    """How many workers died while they held the task ``key`` (the scheduler's count: the
    one running it and those it waited on)."""
    try:
        return int(client.run_on_scheduler(_suspicious, key=key))
    except Exception:         # a scheduler without the count: nothing to say
        return 0


def _lost(exc: BaseException) -> WorkerDied:
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        return WorkerDied("its worker died each time the scheduler ran it "
                          "(distributed.scheduler.allowed-failures)")
    return WorkerDied(f"the cluster lost it ({type(exc).__name__}: {exc})")


def run_jobs_dask(fn: Callable, jobs: Sequence, client,
                  report: Callable[[object, object], None],
                  on_retry: Callable[[object, str], None] | None = None,
                  stopped: Callable[[object], object] | None = None) -> None:
    """``fn(job)`` for every job on ``client``'s cluster, in order of submission;
    ``report(job, result)`` as each ends (``result``: fn's return, or a WorkerDied when the
    cluster could not run it), after ``on_retry(job, reason)`` if a worker died while it
    held the job (running it, or with it next in line). A job the scheduler gave up on
    runs again alone once the others have ended. On KeyboardInterrupt the jobs not
    reported are cancelled, those started reported as ``stopped(job)``, and the
    KeyboardInterrupt goes on."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    pending = {client.submit(fn, job, pure=False): job for job in jobs}
    suspects = []               # given up on by the scheduler: run again alone, in order

    def take(fut, job, solo: bool) -> None:
        try:
            result = fut.result()
        except KilledWorker as exc:
            if not solo:
                fut.release()
                suspects.append(job)
                return
            result = _lost(exc)
        except Exception as exc:      # fn isolates a job's own failures: this is the cluster's
            result = _lost(exc)
        else:
            if solo:
                why = ("the scheduler gave up on it after workers it was given to died; it "
                       "ran again alone")
            else:
                deaths = _deaths(client, fut.key)
                why = (f"a worker it was given to died ({deaths} time{'s' * (deaths > 1)}); "
                       "the scheduler gave it to another") if deaths else None
            if why and on_retry is not None:
                on_retry(job, why)
        fut.release()
        report(job, result)

    try:
        for fut in as_completed(list(pending), loop=client.loop):
            take(fut, pending.pop(fut), solo=False)
        while suspects:
            fut = client.submit(fn, suspects[0], pure=False)
            pending[fut] = suspects.pop(0)
            fut.exception()                # waits; a stop here is a KeyboardInterrupt too
            take(fut, pending.pop(fut), solo=True)
    except KeyboardInterrupt:
        try:
            started = {k for keys in client.run(_executing).values() for k in keys}
        except Exception:                 # the cluster is gone too: none reported started
            started = set()
        client.cancel(list(pending))
        if stopped is not None:
            for fut, job in pending.items():
                if fut.key in started:
                    report(job, stopped(job))
            for job in suspects:          # ran (their workers died), not yet again alone
                report(job, stopped(job))
        raise
