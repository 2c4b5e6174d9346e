"""A run along the load path with its outputs: curve.csv grows by a row per accepted step,
summary.json says ``status: running`` until the end, a checkpoint every few steps and at
every stop (a resumed run continues exactly), the ParaView series and the crack figures.

Each job has its own piece: ``_Recorder`` (the rows, the peak's and the series' snapshots),
``_Checkpoints`` (when the loop's state is saved, and the stop a signal asks for),
``_summary`` (the end's report), and ``run_nonlinear`` that joins them."""

from __future__ import annotations

import dataclasses
import signal
import threading
import time

import numpy as np

from .config import Case, SolverConfig
from .errors import CaseError
from .io.curves import START_ROW, column_docs, curve_columns, record_row
from .io.files import BackgroundWrites, write_json
from .io.progress import Progress
from .io.run_dir import CurveWriter, RunDir
from .io.run_outputs import finish_outputs, snapshot_due, whole_state
from .scenes import scene_for
from .solvers.driver import follow_path
from .solvers.linear import OptionsError, SolverError, blas_library
from .solvers.problem import PathProblem
from .zone_growth import Grow
from .zone_growth import snapshot as _snapshot

CHECKPOINT_EVERY = 200    # steps between checkpoints (and one at every stop)
CHECKPOINT_SECONDS = 30.0  # ... and at most this long between two


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived; the run stopped at a step boundary with its outputs."""


class _Signals:
    """SIGINT and SIGTERM noted (not raised) while a path is followed: the run stops at the
    next step boundary with its outputs and a checkpoint."""

    def __init__(self):
        self.received: int | None = None
        self._old: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._note)
        return self

    def _note(self, signum, frame) -> None:
        self.received = signum

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def balance_measure(sc: SolverConfig) -> str:
    """The out-of-balance measure of a run's steps, as summary.json names it: the scheme's
    own (``Settings.measure()``: IMPL-EX's "dofs" or "forces", the second after a semicolon
    where the softening branch has another), else each DOF's residual ("dofs")."""
    own = sc.scheme_settings()
    return own.measure() if hasattr(own, "measure") else "dofs"


class _Recorder:
    """Per accepted step: the progress line, curve.csv's row, and the snapshots: the facet
    fields at the peak (for the crack figure) and, when due, a ParaView frame (written in the
    background). ``book`` is what a checkpoint keeps of them."""

    def __init__(self, case: Case, problem: PathProblem, lattice, rd: RunDir, resume,
                 progress: bool, writes: bool, head: dict, growth=None):
        from .io.lattice_io import polygon_blocks

        self.problem, self.lattice, self.writes = problem, lattice, writes
        self.series_wanted = case.output.fields         # ([output]; the same on every rank)
        self.fields = writes and self.series_wanted     # this rank writes the ParaView series
        self.growth, self.previous = growth, None   # a growing zone, the last step's loop
        self.scene = scene_for(case.require_loading().kind)
        self.book = resume["book"] if resume else {
            "entries": [], "snap": {"peak": (-np.inf, None, None), "last": (None, None)}}
        self.series = rd.path / "series"
        self.curve = None
        if writes:
            columns = curve_columns(self.scene.columns)
            rd.write_summary({**head, "status": "running", "complete": False})
            if self.fields:
                self.series.mkdir(exist_ok=True)
            write_json(rd.path / "curve.json",
                       {"columns": column_docs(self.scene.column_docs, columns)})
            self.curve = CurveWriter(rd.path / "curve.csv",
                                     resume["rows"] if resume else [START_ROW], columns)
        self.bar = Progress(case.name, unit="step", enabled=progress and writes)
        self.blocks = polygon_blocks(lattice) if self.fields else None   # the cells, drawn once
        self.frames = BackgroundWrites()

    def peak(self) -> float:
        top = self.book["snap"]["peak"][0]
        return top if np.isfinite(top) else 0.0

    def on_step(self, rec, q, state) -> None:
        from .io.results import (
            facet_fields,
            write_continuum_vtu,
            write_displacements_vtu,
            write_facet_fields_vtu,
        )

        lattice, system = self.lattice, self.problem.system
        region = lattice.continuum
        if self.growth is not None:     # (before anything is booked: the step is redone)
            self.growth.check(rec.step, lattice, q, self.previous)
        if region is not None:      # the continuum's largest stress so far (MPa, step)
            s1 = region.max_principal(q)
            if s1 > self.book.setdefault("continuum_max", (-np.inf, 0))[0]:
                self.book["continuum_max"] = (s1, rec.step)
        ratio = rec.force / max(self.peak(), rec.force, 1e-300)
        self.bar.update(f"stress {rec.force / lattice.width:.4g} MPa ({ratio:.0%} of the "
                        f"peak), strain {rec.displacement / lattice.height:.3e}")
        if self.writes:
            self.curve.append(record_row(rec, lattice.height, lattice.width,
                                         self.scene.row(rec, self.problem.height,
                                                        self.problem.width)))
        snap = self.book["snap"]
        # the same decisions on every rank (the gather below is collective)
        is_peak = rec.force >= snap["peak"][0]
        due = self.series_wanted and snapshot_due(rec, snap, lattice)
        snap["last"] = (rec.step, state)          # its fields are drawn at the end
        if not (is_peak or due):
            return
        whole = whole_state(system, state)        # MPI: every rank's points on rank 0
        fields = facet_fields(system.model, lattice, whole) if self.writes else None
        if is_peak:
            snap["peak"] = (rec.force, rec.step,
                            fields["crack_opening"] if self.writes else None)
        if due and self.writes:                   # a time series for ParaView
            name = f"step_{rec.step:05d}"
            self.frames.submit(write_facet_fields_vtu, self.series / f"{name}_facets.vtu",
                               lattice, {k: np.array(v) for k, v in fields.items()})
            self.frames.submit(write_displacements_vtu, self.series / f"{name}_cells.vtu",
                               lattice, q.copy(), self.blocks)
            if region is not None:
                self.frames.submit(write_continuum_vtu, self.series / f"{name}_continuum.vtu",
                                   region, q.copy())
            self.book["entries"].append((rec.displacement / lattice.height,
                                         f"series/{name}_facets.vtu"))

    def rebase(self, problem: PathProblem, lattice, loop: dict | None) -> None:
        """After the zone grew: the new lattice's problem; the peak's crack openings moved
        onto its facets (a facet that was continuum had none)."""
        from .continuum.grow import cell_map, per_point, point_map
        from .io.lattice_io import polygon_blocks

        force, step, opening = self.book["snap"]["peak"]
        if opening is not None:     # (per computational point)
            match, _ = point_map(self.lattice, lattice, cell_map(self.lattice, lattice))
            self.book["snap"]["peak"] = (force, step, per_point(np.asarray(opening), match))
        self.book["snap"]["last"] = (None, None)
        self.problem, self.lattice = problem, lattice
        self.blocks = polygon_blocks(lattice) if self.fields else None
        self.previous = None if loop is None else _snapshot(loop)

    def drawn(self) -> dict:
        """The book with the end's crack openings for the figures (collective under MPI);
        the book itself keeps the state (a checkpoint of a stop saves it, and a resumed run
        draws its end from it)."""
        from .io.results import facet_fields

        system = self.problem.system
        last_step, last_state = self.book["snap"]["last"]
        if last_state is None:
            return self.book
        whole = whole_state(system, last_state)
        if not self.writes:
            return self.book
        end = (last_step, facet_fields(system.model, self.lattice, whole)["crack_opening"])
        return {**self.book, "snap": {**self.book["snap"], "last": end}}


class _Checkpoints:
    """The loop's state saved every ``every`` steps, at least every CHECKPOINT_SECONDS (when
    one is taken does not change the result: a resumed run continues exactly) and when a
    signal came, which then stops the run at this step boundary."""

    def __init__(self, rd: RunDir, recorder: _Recorder, every: int, signals: _Signals,
                 ranks: int):
        self.rd, self.recorder, self.every = rd, recorder, every
        self.signals, self.ranks = signals, ranks
        self.last: dict = {"time": time.perf_counter()}

    def save(self, loop: dict) -> None:
        n = len(loop["records"])
        self.recorder.frames.wait()     # a checkpoint lists only frames that are on disk
        self.rd.save_checkpoint({"loop": loop, "loop_step": n,
                                 "rows": self.recorder.curve.rows[:n + 1],
                                 "book": self.recorder.book, "status": "running"})
        self.last["saved"], self.last["time"] = loop, time.perf_counter()

    def on_checkpoint(self, loop: dict) -> None:
        if self.recorder.growth is not None:      # the state a growth redoes the step from
            self.recorder.previous = _snapshot(loop)
            self.recorder.book["zone_growth"] = [dict(e) for e in self.recorder.growth.events]
        if self.ranks > 1:
            return       # the loop's state is rank-local: an MPI run is not checkpointed
        self.last["loop"] = loop
        received = self.signals.received
        if self.recorder.writes and (
                received is not None or len(loop["records"]) % self.every == 0
                or time.perf_counter() - self.last["time"] > CHECKPOINT_SECONDS):
            self.save(loop)
        if received is not None:
            raise Interrupted(signal.Signals(received).name)

    def save_stop(self) -> None:
        """Every stop leaves a checkpoint of its last step."""
        if "loop" in self.last and self.last.get("saved") is not self.last["loop"]:
            self.save(self.last["loop"])


def path_problem(case: Case, lattice) -> PathProblem:
    """The case's load path problem on ``lattice``: its scene's boundary conditions, gauges
    (averaged over d_max) and masses, with the case's PETSc options."""
    load = case.require_loading()
    return scene_for(load.kind).problem(lattice, case.material, load, case.aggregates.d_max,
                                        case.solver.petsc_options)


def _head(case: Case, lattice, problem: PathProblem, base: dict, resume) -> dict:
    """What summary.json says from the start: the run's set-up."""
    sc, system = case.solver, problem.system
    return {**base, "law": "ldpm", "loading": dataclasses.asdict(case.require_loading()),
            "control": sc.control, "scheme": sc.scheme,
            # what max_out_of_balance measures (docs/solvers.md): each DOF's residual, or
            # the cells' moments over their radii of gyration (IMPL-EX's "forces")
            "out_of_balance_measure": balance_measure(sc),
            "n_particles": lattice.n_cells, "n_facets": lattice.n_facets,
            "n_dofs": int(system.assembler.n_free), "solver": system.solver.description,
            "blas": blas_library(),     # MUMPS's speed, hence the default package, rests on it
            "resumed_from_step": resume["loop_step"] if resume else None}


def _summary(head: dict, status: str, error: str | None, res, rows: list, system,
             wall: float) -> dict:
    """The end's summary (before finish_outputs adds the curve's measures)."""
    if res is not None and not res.complete:
        status = "stopped" if res.stop_reason.startswith("wall-time") else "failed"
    summary = {**head, "status": status, "complete": status == "finished",
               "wall_time_s": wall}
    if res is not None:
        summary.update({"factorizations": res.factorizations, "iterations": res.iterations,
                        "loose_steps": res.loose_steps, "stop_reason": res.stop_reason,
                        "failures": [f"step {k}: {m}" for k, m in res.failures[-20:]]})
    else:
        summary.update({"stop_reason": error, "failures": [error]})
    summary["steps"] = len(res.records) if res is not None else max(len(rows) - 1, 0)
    bad = next((k for k, r in enumerate(rows)
                if not all(np.isfinite(v) for v in r if isinstance(v, float))), None)
    if bad is not None:           # never written as a success
        summary.update({"status": "failed", "complete": False,
                        "stop_reason": f"step {bad}: non-finite values in the curve"})
    summary["solver"] = system.solver.description     # as it ended (a fallback: said)
    # the factorizations PETSc made (``factorizations`` counts the matrices a scheme built:
    # the same with a direct solve; fewer with a kept factorization) and the Krylov
    # iterations on a kept one, in this process (a resumed run counts from its resumption)
    summary["lu_factorizations"] = system.solver.factorizations
    summary["krylov_iterations"] = system.solver.krylov_iterations
    if system.solver.fallback_note:
        summary["failures"].insert(0, system.solver.fallback_note)
    return summary


def run_nonlinear(case: Case, meso, lattice, rd: RunDir, base: dict, progress: bool = False,
                  checkpoint_every: int = CHECKPOINT_EVERY, growth=None):
    """LDPM run along the load path with its outputs (the module's docstring). ``growth``:
    the zone_growth.ZoneGrowth of a zone that grows (its last zone rebuilt on a resume).
    Returns (summary, curve rows)."""
    sc = case.solver
    t0 = time.perf_counter()
    resume = rd.checkpoint
    if growth is not None and resume is not None:
        rebuilt = growth.rebuild(resume["book"].get("zone_growth", []))
        if rebuilt is not None:
            lattice, meso = rebuilt
    problem = path_problem(case, lattice)
    system = problem.system
    writes = system.assembler.rank == 0          # MPI: only rank 0 writes
    if growth is not None and system.assembler.size > 1:
        system.destroy()
        raise CaseError("[model] grow = true: a zone grows on one MPI rank only (the facet "
                        "state is rank-local); set grow = false")
    head = _head(case, lattice, problem, base, resume)
    # a stop from the moment the summary says running is taken at the next step boundary
    # (with a checkpoint), also while the recorder sets up (seconds on a busy machine)
    # and noted, not raised, until the outputs are written: a stop raised in them once
    # left a run that had finished with neither its summary nor its checkpoint
    with _Signals() as signals:
        recorder = _Recorder(case, problem, lattice, rd, resume, progress, writes, head, growth)
        if growth is not None and resume is not None:    # a growth at once redoes from there
            recorder.previous = _snapshot(resume["loop"])
        checkpoints = _Checkpoints(rd, recorder, checkpoint_every, signals, system.assembler.size)
        status, error, res = "finished", None, None
        try:
            loop = resume["loop"] if resume else None
            while True:
                try:
                    res = follow_path(problem, sc.path, sc.scheme_settings(),
                                      on_step=recorder.on_step,
                                      on_checkpoint=checkpoints.on_checkpoint, resume=loop)
                    break
                except Grow as exc:      # the zone widens; the step is redone on it
                    old = problem
                    problem, lattice, meso, loop = growth.grow(
                        exc, problem, lattice, lambda lat: path_problem(case, lat),
                        sc.scheme_settings().iteration, t0)
                    old.system.destroy()
                    system = problem.system
                    recorder.rebase(problem, lattice, loop)
                    # a stop before the redone step's end checkpoints the state it starts from,
                    # on the lattice its growths say (the old loop's lists have moved on since)
                    checkpoints.last.pop("loop", None)
                    if loop is not None:
                        checkpoints.last["loop"] = loop
                    recorder.book["zone_growth"] = [dict(e) for e in growth.events]
        except Interrupted as exc:
            status, error = "interrupted", f"interrupted by {exc} (resumable: --resume)"
        except (OptionsError, CaseError) as exc:     # the user's input: said, not a result
            if writes:
                recorder.curve.close()
                rd.write_summary({**head, "status": "failed", "complete": False,
                                  "stop_reason": f"input error: {exc}"})
            system.destroy()
            raise
        except SolverError as exc:
            status, error = "failed", f"solver error: {exc}"
        finally:
            recorder.bar.close()
            recorder.frames.close()
        rows = recorder.curve.rows if writes else []
        if growth is not None:        # the run's lattice is the last zone's
            head.update({"n_particles": lattice.n_cells, "n_facets": lattice.n_facets,
                         "n_dofs": int(system.assembler.n_free),
                         "zone": {**head["zone"], **growth.report(),
                                  "final_n_cells": int(meso.n)}})
        summary = _summary(head, status, error, res, rows, system, time.perf_counter() - t0)
        if writes and status == "interrupted":
            # said before the figures (seconds on a busy machine): a study that kills a worker
            # slower than its grace still finds the run marked interrupted, its checkpoint saved
            rd.write_summary(summary)
        drawn = recorder.drawn()
        system.destroy()
        if not writes:
            return summary, rows
        recorder.curve.close()
        finish_outputs(rd, drawn, meso, lattice, rows, summary, case)
        if growth is not None and growth.events and case.output.figures:   # the zone grown
            from .io.plots import save_zone

            save_zone(rd.path / "zone.png", growth.first, lattice, meso, case.specimen, case.name,
                      tuple(growth.events))
        if summary["status"] == "finished":
            rd.save_checkpoint({"status": "finished", "summary": summary, "rows": rows,
                                "loop_step": summary["steps"], "book": {}})
        else:
            checkpoints.save_stop()
        rd.write_summary(summary)
        return summary, rows
