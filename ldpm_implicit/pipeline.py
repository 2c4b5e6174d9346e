"""The stages of a run end to end (generation, tessellation, loading) with their outputs: what
``ldpm`` and the public API (api.py) call. Outputs stream into the run's directory (curve.csv
row by row, summary.json from the start, a checkpoint every few steps and at every stop):
an interrupted run keeps every accepted step and can be resumed."""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from pathlib import Path

import numpy as np

from .config import Case, SolverConfig
from .errors import CaseError
from .io.curves import START_ROW, column_docs, curve_columns, record_row
from .io.files import BackgroundWrites, write_json
from .io.progress import Progress
from .io.run_dir import CurveWriter, RunDir, cached_summary
from .io.run_outputs import finish_outputs, snapshot_due, whole_state
from .scenes import scene_for
from .solvers.driver import follow_path
from .solvers.linear import OptionsError, SolverError
from .solvers.problem import PathProblem

# a run's status and the exit code ``ldpm`` gives for it (README, "Exit codes")
EXIT_CODES = {"finished": 0, "failed": 3, "stopped": 4, "interrupted": 4}
CHECKPOINT_EVERY = 200    # steps between checkpoints (and one at every stop)
CHECKPOINT_SECONDS = 30.0  # ... and at most this long between two
# bounds on the work a case may ask for (``allow_large`` lifts them): a typo in a size or a
# spacing must not run for hours or exhaust the memory
MAX_PARTICLES = 200_000
MAX_GRID_POINTS = 20_000_000     # about 4 GiB of grid arrays at ~200 bytes a point


def mpi_rank() -> int:
    from petsc4py import PETSc

    return PETSc.COMM_WORLD.getRank()


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived; the run stopped at a step boundary with its outputs."""


def check_limits(case: Case, allow_large: bool = False) -> None:
    """Estimated particles and grid points against the bounds, before any work."""
    if allow_large:
        return
    agg, spec = case.aggregates, case.specimen
    area = spec.width * spec.height
    # at most this many particles: the aggregate area in discs of the smallest diameter
    n = agg.fraction * area / (np.pi / 4 * agg.d_min**2)
    if n > MAX_PARTICLES:
        raise CaseError(f"[specimen] width x height = {area:.4g} mm^2 with d_min = "
                        f"{agg.d_min} mm: up to {n:.3g} particles (limit {MAX_PARTICLES}); "
                        "--allow-large if meant")
    if case.tessellation.method == "grid":
        pts = area / case.spacing() ** 2
        if pts > MAX_GRID_POINTS:
            raise CaseError(f"[tessellation] spacing = {case.spacing():.3g} mm: {pts:.3g} grid "
                            f"points (limit {MAX_GRID_POINTS:.3g}, ~{pts * 200 / 2**30:.0f} "
                            "GiB); --allow-large if meant")


# --------------------------------------------------------------------------- generation
def generation_summary(case: Case, meso, times: dict) -> dict:
    sieves = meso.sieves
    return {"case": case.name, "particles_source": "generated", "seed": case.seed,
            "inputs": {"particles": case.inputs_hash("particles")},
            "n_particles": meso.n, "fraction_target": case.aggregates.fraction,
            "fraction_actual": meso.fraction,
            "grading_2d": "mass fractions passing taken as area fractions of the section",
            "intervals": [
                {"d_lo_mm": float(sieves[k]), "d_hi_mm": float(sieves[k + 1]),
                 "area_target_mm2": float(meso.target_area[k]),
                 "area_actual_mm2": float(meso.interval_area()[k]),
                 "n_particles": int((meso.interval == k).sum())}
                for k in range(len(sieves) - 1)],
            "wall_time_s": times}


def generate(case: Case, out: Path | None = None, progress: bool = False,
             allow_large: bool = False):
    """The case's mesostructure; with ``out``: particles.csv, mesostructure.png/.vtu and the
    generation's summary.json there. Returns (meso, summary)."""
    from .geometry import generate_mesostructure
    from .io.particles import write_particles
    from .io.plots import save_mesostructure
    from .io.vtk import write_mesostructure_vtu

    check_limits(case, allow_large)
    meso, times = generate_mesostructure(case, progress=progress)
    summary = generation_summary(case, meso, times)
    if out is not None:
        t0 = time.perf_counter()
        write_particles(out / "particles.csv", meso)
        save_mesostructure(out / "mesostructure.png", meso, case.name)
        write_mesostructure_vtu(out / "mesostructure.vtu", meso)
        times["output_s"] = time.perf_counter() - t0
        write_json(out / "summary.json", summary)
    return meso, summary


def mesostructure(case: Case, out: Path | None, progress: bool = False,
                  allow_large: bool = False):
    """out/particles.csv when the inputs that made it are this case's (the hash in its
    summary), else generated (and written to out). Returns (meso, generation summary)."""
    from .io.particles import read_particles

    if out is not None and (out / "particles.csv").exists():
        s = cached_summary(out, "particles", case.inputs_hash("particles"))
        if s is not None:
            meso = read_particles(out / "particles.csv", case.specimen.width,
                                  case.specimen.height)
            return meso, {**s, "particles_source": "particles.csv"}
    return generate(case, out, progress, allow_large)


def tessellate(case: Case, meso, method: str | None = None, allow_large: bool = False):
    from .tessellation import tessellate as make

    check_limits(case, allow_large)
    if meso.n < 3:
        raise CaseError(f"{meso.n} particle(s): too few particles for a lattice (at least "
                        "3; a larger specimen or a larger fraction)")
    return make(case, meso, method)


def tessellation_summary(lattice, meso) -> dict:
    from .tessellation.quality import closure, containment

    cont = containment(lattice, meso)
    return {"method": lattice.method, "spacing_mm": lattice.spacing,
            "n_points": lattice.info.get("n_points"), "n_cells": lattice.n_cells,
            "n_facets": lattice.n_facets, "n_platen_facets": int(lattice.platen.sum()),
            "n_kneed_facets": lattice.info.get("n_kneed"),
            "total_cell_area_mm2": float(lattice.cell_area.sum()),
            "specimen_area_mm2": lattice.width * lattice.height,
            "containment_min": float(cont.min()), "containment_mean": float(cont.mean()),
            "aggregates_below_99.5pct": int((cont < 0.995).sum()),
            "sum_length_lij_over_2A": closure(lattice),
            "wall_time_s": lattice.info.get("time_s")}


# --------------------------------------------------------------------------- runs
def run_case(case: Case, out: Path, progress: bool = False, mode: str = "new",
             allow_large: bool = False, checkpoint_every: int = CHECKPOINT_EVERY):
    """``ldpm run``: generation (or the cached particles), tessellation and the loading, all
    outputs in ``out``. mode: "new" (refuses a folder with another run's results),
    "overwrite" or "resume". Returns (summary, meso, lattice, curve rows)."""
    load = case.require_loading()
    if case.material.law == "elastic" and load.displacement <= 0:
        raise CaseError("[loading] displacement: an elastic run needs a value > 0 (mm)")
    rank = mpi_rank()
    if rank != 0 and mode == "resume":
        raise CaseError("--resume: a run on several MPI ranks is not checkpointed (run it on "
                        "one rank to resume)")
    rd = RunDir(out, case.inputs_hash("run"), mode, rank)
    if rd.checkpoint is not None and rd.checkpoint.get("status") == "finished":
        return rd.checkpoint["summary"], None, None, rd.checkpoint["rows"]
    # MPI: rank 0 writes; the others generate the same specimen (one seed, one stream)
    meso, gen = mesostructure(case, rd.path if rank == 0 else None, progress and rank == 0,
                              allow_large)
    lattice = tessellate(case, meso, allow_large=allow_large)
    base = {"case": case.name, "seed": case.seed,
            "inputs": {**gen.get("inputs", {}), "lattice": case.inputs_hash("lattice"),
                       "run": rd.run_hash},
            "particles_source": gen.get("particles_source"),
            "tessellation": tessellation_summary(lattice, meso)}
    if case.material.law == "elastic":
        summary = {**base, **run_elastic(case, lattice, rd.path), "status": "finished",
                   "complete": True}
        if rank == 0:
            rd.write_summary(summary)
        return summary, meso, lattice, []
    summary, rows = run_nonlinear(case, meso, lattice, rd, base, progress, checkpoint_every)
    return summary, meso, lattice, rows


def run_elastic(case: Case, lattice, out: Path) -> dict:
    """Elastic run: one linear solve for the case's platen displacement."""
    from .io.results import write_displacements_vtu
    from .mechanics.model import affine_elastic_constants
    from .solvers.static import apparent_elastic, elastic_solution, make_system

    load = case.require_loading()
    t0 = time.perf_counter()
    model = scene_for(load.kind).model(lattice, case.material, load, elastic=True)
    system = make_system(model, case.solver.petsc_options)
    try:
        t1 = time.perf_counter()
        sol = elastic_solution(system, load.displacement)
        t2 = time.perf_counter()
        app = apparent_elastic(lattice, sol["q"], sol["f"], model)
        summary = {"law": "elastic", "loading": dataclasses.asdict(load), **app,
                   **affine_elastic_constants(lattice, case.material.params),
                   "n_dofs": int(system.assembler.n_free), "n_facets": lattice.n_facets,
                   "n_particles": lattice.n_cells, "solver": system.solver.description,
                   "wall_time_s": {"setup_s": t1 - t0, "solve_s": t2 - t1}}
        if system.assembler.rank == 0:
            write_displacements_vtu(out / "displacements.vtu", lattice, sol["q"])
    finally:
        system.destroy()
    return summary


def path_problem(case: Case, lattice) -> PathProblem:
    """The case's load path problem on ``lattice``: its scene's boundary conditions, gauges
    (averaged over d_max) and masses, with the case's PETSc options."""
    load = case.require_loading()
    return scene_for(load.kind).problem(lattice, case.material, load, case.aggregates.d_max,
                                        case.solver.petsc_options)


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


def run_nonlinear(case: Case, meso, lattice, rd: RunDir, base: dict, progress: bool = False,
                  checkpoint_every: int = CHECKPOINT_EVERY):
    """LDPM run along the load path. curve.csv grows by a row per accepted step; summary.json
    says ``status: running`` until the end; the ParaView series, crack figures and the
    final summary follow. Returns (summary, curve rows)."""
    from .io.lattice_io import polygon_blocks
    from .io.results import facet_fields, write_displacements_vtu, write_facet_fields_vtu

    load, sc = case.require_loading(), case.solver
    scene = scene_for(load.kind)
    t0 = time.perf_counter()
    problem = path_problem(case, lattice)
    system = problem.system
    model = system.model
    writes = system.assembler.rank == 0          # MPI: only rank 0 writes
    columns = curve_columns(scene.columns)
    resume = rd.checkpoint
    book = resume["book"] if resume else {"entries": [], "snap": {"peak": (-np.inf, None, None),
                                                                  "last": (None, None)}}
    head = {**base, "law": "ldpm", "loading": dataclasses.asdict(load), "control": sc.control,
            "scheme": sc.scheme,
            # what max_out_of_balance measures (docs/solvers.md): each DOF's residual, or
            # the cells' moments over their radii of gyration (IMPL-EX's "forces")
            "out_of_balance_measure": balance_measure(sc),
            "n_particles": lattice.n_cells, "n_facets": lattice.n_facets,
            "n_dofs": int(system.assembler.n_free), "solver": system.solver.description,
            "resumed_from_step": resume["loop_step"] if resume else None}
    series = rd.path / "series"
    curve = None
    if writes:
        rd.write_summary({**head, "status": "running", "complete": False})
        series.mkdir(exist_ok=True)
        write_json(rd.path / "curve.json", {"columns": column_docs(scene.column_docs,
                                                                   columns)})
        curve = CurveWriter(rd.path / "curve.csv", resume["rows"] if resume else [START_ROW],
                            columns)
    bar = Progress(case.name, unit="step", enabled=progress and writes)
    signals = _Signals()

    blocks = polygon_blocks(lattice) if writes else None     # the cells, drawn once
    frames = BackgroundWrites()

    def on_step(rec, q, state):
        ratio = rec.force / max(peak_of(), rec.force, 1e-300)
        bar.update(f"stress {rec.force / lattice.width:.4g} MPa ({ratio:.0%} of the peak), "
                   f"strain {rec.displacement / lattice.height:.3e}")
        if writes:
            curve.append(record_row(rec, lattice.height, lattice.width,
                                    scene.row(rec, problem.height, problem.width)))
        snap = book["snap"]
        # the same decisions on every rank (the gather below is collective)
        is_peak = rec.force >= snap["peak"][0]
        due = snapshot_due(rec, snap, lattice)
        snap["last"] = (rec.step, state)          # its fields are drawn at the end
        if not (is_peak or due):
            return
        whole = whole_state(system, state)        # MPI: every rank's points on rank 0
        fields = facet_fields(model, lattice, whole) if writes else None
        if is_peak:
            snap["peak"] = (rec.force, rec.step, fields["crack_opening"] if writes else None)
        if due and writes:                        # a time series for ParaView
            name = f"step_{rec.step:05d}"
            frames.submit(write_facet_fields_vtu, series / f"{name}_facets.vtu", lattice,
                          {k: np.array(v) for k, v in fields.items()})
            frames.submit(write_displacements_vtu, series / f"{name}_cells.vtu", lattice,
                          q.copy(), blocks)
            book["entries"].append((rec.displacement / lattice.height,
                                    f"series/{name}_facets.vtu"))

    def peak_of() -> float:
        return book["snap"]["peak"][0] if np.isfinite(book["snap"]["peak"][0]) else 0.0

    last = {"time": time.perf_counter()}

    def save(loop: dict) -> None:
        n = len(loop["records"])
        frames.wait()           # a checkpoint lists only frames that are on disk
        rd.save_checkpoint({"loop": loop, "loop_step": n, "rows": curve.rows[:n + 1],
                            "book": book, "status": "running"})
        last["saved"], last["time"] = loop, time.perf_counter()

    def on_checkpoint(loop: dict) -> None:
        if system.assembler.size > 1:
            return       # the loop's state is rank-local: an MPI run is not checkpointed
        last["loop"] = loop
        # every N steps, and at least every CHECKPOINT_SECONDS (when one is taken does
        # not change the result: a resumed run continues exactly)
        if writes and (signals.received is not None
                       or len(loop["records"]) % checkpoint_every == 0
                       or time.perf_counter() - last["time"] > CHECKPOINT_SECONDS):
            save(loop)
        if signals.received is not None:
            raise Interrupted(signal.Signals(signals.received).name)

    status, error, res = "finished", None, None
    try:
        with signals:
            res = follow_path(problem, sc.path, sc.scheme_settings(), on_step=on_step,
                              on_checkpoint=on_checkpoint,
                              resume=resume["loop"] if resume else None)
    except Interrupted as exc:
        status, error = "interrupted", f"interrupted by {exc} (resumable: --resume)"
    except (OptionsError, CaseError) as exc:     # the user's input: said, not a result
        if writes:
            curve.close()
            rd.write_summary({**head, "status": "failed", "complete": False,
                              "stop_reason": f"input error: {exc}"})
        system.destroy()
        raise
    except SolverError as exc:
        status, error = "failed", f"solver error: {exc}"
    finally:
        bar.close()
        frames.close()
    if res is not None and not res.complete:
        status = "stopped" if res.stop_reason.startswith("wall-time") else "failed"
    rows = curve.rows if writes else []
    summary = {**head, "status": status, "complete": status == "finished",
               "wall_time_s": time.perf_counter() - t0}
    if res is not None:
        summary.update({"factorizations": res.factorizations, "iterations": res.iterations,
                        "loose_steps": res.loose_steps, "stop_reason": res.stop_reason,
                        "failures": [f"step {k}: {m}" for k, m in res.failures[-20:]]})
    else:
        summary.update({"stop_reason": error, "failures": [error]})
    summary["steps"] = len(res.records) if res is not None else max(len(rows) - 1, 0)
    summary["solver"] = system.solver.description     # as it ended (a fallback: said)
    if system.solver.fallback_note:
        summary["failures"].insert(0, system.solver.fallback_note)
    # the end's crack openings for the figures; the book itself keeps the state (a
    # checkpoint of a stop saves it, and a resumed run draws its end from it)
    last_step, last_state = book["snap"]["last"]
    drawn = book
    if last_state is not None:                    # collective under MPI
        whole = whole_state(system, last_state)
        if writes:
            end = (last_step, facet_fields(model, lattice, whole)["crack_opening"])
            drawn = {**book, "snap": {**book["snap"], "last": end}}
    system.destroy()
    if not writes:
        return summary, rows
    curve.close()
    finish_outputs(rd, drawn, meso, lattice, rows, summary, case)
    if status == "finished":
        rd.save_checkpoint({"status": "finished", "summary": summary, "rows": rows,
                            "loop_step": summary["steps"], "book": {}})
    elif "loop" in last and last.get("saved") is not last["loop"]:
        save(last["loop"])           # every stop leaves a checkpoint of its last step
    rd.write_summary(summary)
    return summary, rows
