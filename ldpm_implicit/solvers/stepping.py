"""The step loop the schemes share (docs/solvers.md, "Step schemes").

A scheme is one module behind the ``StepScheme`` protocol:

- ``attempt()``: predict and solve the next step, and accept or reject it; returns the
  accepted step (the scheme's own object), or None after a rejection (the loop asks again),
  or raises ``SchemeStop`` where the path cannot go on (a failure: the run is incomplete);
- ``commit(step)``: book the accepted step (energies, history) and return its StepRecord;
- ``next_length(record)``: choose the next step's control and length; returns a stop reason
  where the scheme ends the path itself (a failure), else None;
- ``result(stop, complete, wall)``: the PathResult;
- its state between two steps: the attributes named in ``LOOP`` (what a checkpoint keeps and
  a resumed run restores; ``state`` is the system's facet state), and ``step``, ``records``,
  ``track`` (the loop's ``Peak``), ``q``, ``max_steps``.

The loop owns what every scheme shares: the wall-time safety stop (before every attempt),
the step cap, the records and ``on_step``, the peak (updated between ``commit`` and
``next_length``), the targets (``target_reached``) and the checkpoints.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, ClassVar, Protocol

import numpy as np

from .path import PathResult, PathSettings, Peak, StepRecord, out_of_time, target_reached


class SchemeStop(Exception):
    """The path cannot go on; the message is the run's stop reason (incomplete)."""


class StepScheme(Protocol):
    """What the loop needs of a step scheme (see the module docstring)."""

    LOOP: ClassVar[tuple[str, ...]]
    step: int
    records: list[StepRecord]
    track: Peak
    q: np.ndarray
    max_steps: int

    def attempt(self) -> Any: ...

    def commit(self, accepted: Any) -> StepRecord: ...

    def next_length(self, record: StepRecord) -> str | None: ...

    def result(self, stop: str, complete: bool, wall: float) -> PathResult: ...


class PeakMixin:
    """``peak`` and ``passed_peak`` of a scheme, read from the loop's ``track``."""

    track: Peak

    @property
    def peak(self) -> float:
        return self.track.peak

    @property
    def passed_peak(self) -> bool:
        return self.track.passed


def loop_state(scheme: StepScheme) -> dict:
    """The scheme's state between two steps, by the names of its LOOP (a checkpoint)."""
    return {k: scheme.system.state if k == "state" else getattr(scheme, k)
            for k in scheme.LOOP}


def restore(scheme: StepScheme, resume: dict) -> None:
    """Set the scheme's state from a checkpoint's ``loop_state`` dict (a name it lacks, from
    a checkpoint of an older version, keeps the scheme's initial value)."""
    for k in scheme.LOOP:
        if k not in resume:
            continue
        if k == "state":
            scheme.system.state = resume[k]
        else:
            setattr(scheme, k, resume[k])


def run_steps(scheme: StepScheme, settings: PathSettings, height: float, width: float,
              on_step: Callable | None = None, on_checkpoint: Callable | None = None
              ) -> PathResult:
    """Step ``scheme`` along the load path until a target of ``settings``, its step cap, its
    wall-time limit or a failure; returns the scheme's PathResult (``complete`` false unless
    a target ended the run)."""
    t_start = time.perf_counter()
    stop = f"maximum number of steps ({scheme.max_steps}) reached"
    complete = True
    while scheme.step < scheme.max_steps:
        # checked before every attempt, failed ones too (a run of cuts and damped retries
        # took 45 s past a 150 s cap)
        if why := out_of_time(settings, t_start):
            stop, complete = why, False
            break
        try:
            accepted = scheme.attempt()
        except SchemeStop as exc:
            stop, complete = str(exc), False
            break
        if accepted is None:
            continue
        rec = scheme.commit(accepted)
        scheme.records.append(rec)
        if on_step is not None:
            on_step(rec, scheme.q, scheme.system.state)
        scheme.track.update(rec.force)
        if why := scheme.next_length(rec):
            stop, complete = why, False
            break
        track = scheme.track
        if reached := target_reached(settings, rec.force, track.peak, track.passed,
                                     rec.displacement, height, rec.gauge / width):
            stop = reached
            break
        if on_checkpoint is not None:
            on_checkpoint(loop_state(scheme))
    # the step cap is a safety stop, not a target: a run that hit it is incomplete
    complete = complete and not stop.startswith("maximum number of steps")
    return scheme.result(stop, complete, time.perf_counter() - t_start)
