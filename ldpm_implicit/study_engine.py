"""The local engine of a study: worker processes that survive what happens to them.

Each worker is a spawned process (PETSc must start in each) with a pipe of its own, given one
job at a time. No queue is shared, so a worker killed at any moment (SIGKILL, the OOM killer)
holds no lock the others need: the engine sees its pipe close or its process end, reruns its
job once (``RETRIES``) in a fresh worker, and then reports it failed with the reason. A stop
of the study (SIGINT, or SIGTERM turned into KeyboardInterrupt by the CLI) asks each busy
worker to stop (SIGINT: a run in its load path stops at the next step with a checkpoint),
waits ``GRACE_S`` for their answers and kills the rest: the study ends within seconds, every
finished job kept. A worker exits when the study's process is gone.

The engine knows nothing of specimens: ``run_jobs`` takes a picklable function of one job
and the jobs, and calls ``report(job, result)`` for each as it ends.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing import resource_tracker
from multiprocessing.connection import Connection, wait

from .errors import StopSignal

RETRIES = 1          # a job whose worker died is run again this many times
GRACE_S = 5.0        # after a stop: how long busy workers have to stop with a checkpoint
POLL_S = 0.5         # the engine's wait between two looks at its workers
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class WorkerDied(Exception):
    """A job's worker ended without an answer (killed, or it crashed)."""


_stop_asked = False


def _worker_stop(signum, frame):
    """The first stop raised; a second (the batch system's group signal and the engine's
    own both reach a busy worker) would break into the first one's way out."""
    global _stop_asked
    if not _stop_asked:
        _stop_asked = True
        raise StopSignal


def stop_asked() -> bool:
    """In a worker: whether the study asked it to stop. A job's own error handling asks this,
    so that a stop landing in an import (numpy turns KeyboardInterrupt into ImportError) is
    not recorded as the job's failure."""
    return _stop_asked


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.2)
    os._exit(1)      # the study is gone (kill -9 of it): stop writing


def _worker_main(conn: Connection, fn: Callable, parent: int) -> None:
    """A worker: jobs from its pipe until it closes. It starts with the stop signals ignored
    (the engine starts it so) and installs its handlers here, once its watch on the parent
    runs (a stop inside a thread's start breaks threading's lock: a RuntimeError); whatever
    a stop ends in, the worker returns quietly, no traceback (the engine stops or kills a
    worker that did not take it, and reports its job)."""
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    try:
        for s in STOP_SIGNALS:
            signal.signal(s, _worker_stop)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)   # blocked by _start
        while True:
            try:
                job = conn.recv()
            except EOFError:
                return
            answer = fn(job)
            if _stop_asked:
                return     # whatever the job made of the stop: the engine reports it stopped
            conn.send(answer)
    except (KeyboardInterrupt, BrokenPipeError, EOFError):
        return             # the study stopped: its engine reports the job as not done
    except BaseException:
        if _stop_asked:
            return         # an error the stop caused where it landed
        raise
    finally:               # a signal after the last job ends no frame with a traceback
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: Connection
    job: object = None
    index: int = -1
    started: float = field(default_factory=time.monotonic)


def _start(ctx, fn: Callable) -> _Worker:
    here, there = ctx.Pipe()
    proc = ctx.Process(target=_worker_main, args=(there, fn, os.getpid()), daemon=True)
    # The child must start with the stop signals ignored (a disposition survives fork and
    # exec): one in its first moments is then no traceback from the interpreter's start.
    # So this process ignores them while it starts the child, with them blocked: one
    # arriving meanwhile stays pending (Linux keeps a blocked signal even when ignored) and
    # is taken when unblocked; one already pending is discarded by SIG_IGN, so it is noted
    # first and raised again. The mask survives the spawn too: the worker unblocks them
    # once its handlers are in place (before, every worker but a study's first ran deaf to
    # its stop). multiprocessing's resource tracker unblocks them when it starts (3.11), so
    # it is started before the window, where it would discard a stop (the first worker's).
    resource_tracker.ensure_running()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    pending = signal.sigpending() & set(STOP_SIGNALS)
    handlers = {s: signal.signal(s, signal.SIG_IGN) for s in STOP_SIGNALS}
    try:
        proc.start()
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
        for s in pending:
            signal.raise_signal(s)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    there.close()
    return _Worker(proc, here)


def _answer(w: _Worker):
    """The worker's answer, or WorkerDied when it ended without one."""
    try:
        if w.conn.poll():
            return w.conn.recv()
    except (EOFError, OSError):
        pass
    w.process.join(1.0)
    code = w.process.exitcode
    how = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
           else f"exit code {code}")
    return WorkerDied(f"its worker process died ({how})")


def run_jobs(fn: Callable, jobs: Sequence, processes: int,
             report: Callable[[object, object], None],
             on_retry: Callable[[object, str], None] | None = None,
             stopped: Callable[[object], object] | None = None) -> None:
    """``fn(job)`` for every job in ``processes`` workers; ``report(job, result)`` as each
    ends, where ``result`` is fn's return or a WorkerDied after RETRIES reruns (each
    announced by ``on_retry(job, reason)``). On KeyboardInterrupt the busy workers are
    stopped (``stopped(job)`` is reported for those that do not answer within GRACE_S) and
    the KeyboardInterrupt goes on."""
    ctx = multiprocessing.get_context("spawn")
    todo = deque(enumerate(jobs))
    tries = [0] * len(jobs)
    workers: list[_Worker] = []
    n = max(1, min(processes, len(jobs)))
    try:
        while todo or any(w.job is not None for w in workers):
            workers = [w for w in workers if w.process.is_alive() or w.job is not None]
            while todo and (len(workers) < n or any(w.job is None for w in workers)):
                idle = next((w for w in workers if w.job is None), None)
                if idle is None:
                    idle = _start(ctx, fn)
                    workers.append(idle)
                idle.index, idle.job = todo.popleft()
                try:
                    idle.conn.send(idle.job)
                except OSError:
                    pass               # it died already: seen below as a death
            busy = [w for w in workers if w.job is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy], POLL_S)
            for w in busy:
                if w.conn not in ready and w.process.sentinel not in ready:
                    continue
                result, job, k = _answer(w), w.job, w.index
                w.job = None
                if isinstance(result, WorkerDied):
                    _retire(w)
                    if tries[k] < RETRIES:
                        tries[k] += 1
                        if on_retry is not None:
                            on_retry(job, str(result))
                        todo.appendleft((k, job))
                        continue
                report(job, result)
    except KeyboardInterrupt:
        _stop(workers, report, stopped)
        raise
    finally:
        for w in workers:
            _retire(w)


def _stop(workers: list[_Worker], report, stopped) -> None:
    """Each busy worker asked to stop (its run checkpoints at the next step); answers taken
    for GRACE_S, then the rest killed and reported as ``stopped(job)``."""
    busy = [w for w in workers if w.job is not None and w.process.is_alive()]
    for w in busy:
        try:
            os.kill(w.process.pid, signal.SIGINT)
        except OSError:
            pass
    deadline = time.monotonic() + GRACE_S
    while busy and time.monotonic() < deadline:
        try:
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy],
                         max(0.05, deadline - time.monotonic()))
        except KeyboardInterrupt:
            break                                   # a second Ctrl-C: stop waiting
        for w in [w for w in busy if w.conn in ready or w.process.sentinel in ready]:
            result = _answer(w)
            busy.remove(w)
            if not isinstance(result, WorkerDied):
                report(w.job, result)
            elif stopped is not None:
                report(w.job, stopped(w.job))
            w.job = None
    for w in busy:
        _retire(w)
        if stopped is not None:
            report(w.job, stopped(w.job))
        w.job = None


def _retire(w: _Worker) -> None:
    """Close the pipe (an idle worker then ends itself) and make sure the process is gone."""
    try:
        w.conn.close()
    except OSError:
        pass
    w.process.join(0.5 if w.job is None else 0.0)
    if w.process.is_alive():
        w.process.kill()
        w.process.join(1.0)
