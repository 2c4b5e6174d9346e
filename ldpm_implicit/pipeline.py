"""The stages of a run end to end (generation, tessellation, loading) with their outputs: what
``ldpm`` and the public API (api.py) call. Outputs stream into the run's directory (curve.csv
row by row, summary.json from the start, a checkpoint every few steps and at every stop):
an interrupted run keeps every accepted step and can be resumed."""

from __future__ import annotations

import dataclasses
import time
import warnings
from pathlib import Path

import numpy as np

from .config import Case
from .errors import CaseError, LdpmWarning
from .io.curves import curve_columns
from .io.files import write_json
from .io.run_dir import RunDir, cached_summary
from .path_run import CHECKPOINT_EVERY, path_problem, run_nonlinear  # noqa: F401
from .scenes import scene_for

# a run's status and the exit code ``ldpm`` gives for it (README, "Exit codes")
EXIT_CODES = {"finished": 0, "failed": 3, "stopped": 4, "interrupted": 4}
# bounds on the work a case may ask for (``allow_large`` lifts them): a typo in a size or a
# spacing must not run for hours or exhaust the memory
MAX_PARTICLES = 200_000
MAX_GRID_POINTS = 20_000_000     # about 4 GiB of grid arrays at ~200 bytes a point
# what even allow_large does not lift: more than any machine holds (numpy's own limits)
HARD_MAX_PARTICLES = 1e9
HARD_MAX_GRID_POINTS = 1e11
# a lattice represents its specimen with at least this many particles across the smaller
# side (sqrt(n x smaller / larger)); fewer give a peak of hundreds of MPa or nu near 1
MIN_PARTICLES_ACROSS = 3.0
# a generation that placed less than this share of its target fraction is refused
MIN_FRACTION_REACHED = 0.5


def mpi_rank() -> int:
    from petsc4py import PETSc

    return PETSc.COMM_WORLD.getRank()


def check_limits(case: Case, allow_large: bool = False) -> None:
    """Estimated particles and grid points against the bounds, before any work."""
    agg, spec = case.aggregates, case.specimen
    area = spec.area
    # at most this many particles: the aggregate area in discs of the smallest diameter
    n = agg.fraction * area / (np.pi / 4 * agg.d_min**2)
    pts = area / case.spacing() ** 2 if case.tessellation.method == "grid" else 0.0
    limit_n, limit_pts = ((HARD_MAX_PARTICLES, HARD_MAX_GRID_POINTS) if allow_large else
                          (MAX_PARTICLES, MAX_GRID_POINTS))
    hint = "--allow-large if meant" if not allow_large else "more than any machine holds"
    if not n <= limit_n:
        raise CaseError(f"[specimen] width x height = {area:.4g} mm^2 with d_min = "
                        f"{agg.d_min} mm: up to {n:.3g} particles (limit {limit_n:.3g}); "
                        f"{hint}")
    if not pts <= limit_pts:
        raise CaseError(f"[tessellation] spacing = {case.spacing():.3g} mm: {pts:.3g} grid "
                        f"points (limit {limit_pts:.3g}, ~{pts * 200 / 2**30:.3g} "
                        f"GiB); {hint}")


def check_generated(case: Case, meso) -> None:
    """A mesostructure of no particle, or far short of its target fraction, is refused."""
    agg = case.aggregates
    if meso.n == 0:
        raise CaseError(f"[aggregates] fraction = {agg.fraction}: no particle placed (the "
                        "aggregate area is below one particle of d_min); a larger fraction, "
                        "a smaller d_min or a larger specimen")
    if meso.fraction < MIN_FRACTION_REACHED * agg.fraction:
        raise CaseError(f"[aggregates] fraction = {agg.fraction}: only {meso.fraction:.4f} "
                        f"placed (below {MIN_FRACTION_REACHED:.0%} of the target); a lower "
                        "fraction, a wider grading or a larger max_tries")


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
    """The case's mesostructure; with ``out``: particles.csv, mesostructure.png/.vtu (as
    [output] asks) and the generation's summary.json there. Returns (meso, summary)."""
    from .geometry import generate_mesostructure
    from .io.particles import write_particles
    from .io.plots import save_mesostructure
    from .io.vtk import write_mesostructure_vtu

    check_limits(case, allow_large)
    meso, times = generate_mesostructure(case, progress=progress)
    check_generated(case, meso)
    summary = generation_summary(case, meso, times)
    if out is not None:
        t0 = time.perf_counter()
        write_particles(out / "particles.csv", meso)
        if case.output.figures:
            save_mesostructure(out / "mesostructure.png", meso, case.name)
        if case.output.fields:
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
                                  case.specimen.height, case.specimen.shape)
            return meso, {**s, "particles_source": "particles.csv"}
    return generate(case, out, progress, allow_large)


def tessellate(case: Case, meso, method: str | None = None, allow_large: bool = False):
    """The case's lattice of ``meso`` (its method, or ``method``), with its scene's boundary
    (Scene.boundary: the facets under bearings only, a notch cut)."""
    from .tessellation import tessellate as make

    check_limits(case, allow_large)
    w, h = case.specimen.width, case.specimen.height
    across = np.sqrt(meso.n * min(w, h) / max(w, h))
    if not across >= MIN_PARTICLES_ACROSS:
        raise CaseError(f"{meso.n} particle(s), about {across:.1f} across the specimen's "
                        f"{min(w, h):g} mm side: too few particles for a lattice to represent "
                        f"it (at least {MIN_PARTICLES_ACROSS:g} across); a larger fraction, a "
                        "smaller d_max or a larger specimen")
    lattice = make(case, meso, method)
    if case.loading is not None:     # the scene's boundary: bearings, a notch
        edit = getattr(scene_for(case.loading.kind), "boundary", None)
        if edit is not None:
            lattice = edit(lattice, case.loading)
    return lattice


def zoned_specimen(case: Case, out: Path | None, progress: bool = False,
                   allow_large: bool = False):
    """``[model] adaptive``: the zone of particles an elastic pre-solve marks, in its
    continuum (continuum/zone.py). Its aggregates are generated, never read back (a whole
    specimen's particles.csv has lost the enlarged axes its cut is made with): the whole
    specimen's ([model] zone_aggregates = "whole": particles.csv and its figures written as
    a full run's), or the zone's own (zone_particles.csv, in the zone's coordinates).
    Returns (meso of the zone, lattice, generation summary, zone summary, its growth: a
    zone_growth.ZoneGrowth where [model] grow, else None)."""
    from .continuum.zone import zone_case, zone_lattice
    from .io.particles import write_particles
    from .io.plots import save_zone
    from .zone_growth import ZoneGrowth

    check_limits(case, allow_large)
    whole = None
    gen: dict = {"particles_source": "generated"}
    if case.model.zone_aggregates == "whole":
        whole, gen = generate(case, out, progress, allow_large)
    lattice, meso, zone, info = zone_lattice(case, whole)
    check_generated(zone_case(case, zone), meso)
    if out is not None:
        if whole is None:
            write_particles(out / "zone_particles.csv", meso)
        if case.output.figures:
            save_zone(out / "zone.png", zone, lattice, meso, case.specimen, case.name)
    growth = None
    if case.model.grow and whole is not None and case.material.law != "elastic":
        growth = ZoneGrowth(case, whole, zone, lattice.continuum.constants,
                            info["element_size_mm"])
    return meso, lattice, gen, info, growth


def tessellation_summary(lattice, meso) -> dict:
    from .tessellation.quality import closure, containment

    cont = containment(lattice, meso)
    return {"method": lattice.method, "spacing_mm": lattice.spacing,
            "n_points": lattice.info.get("n_points"), "n_cells": lattice.n_cells,
            "n_facets": lattice.n_facets, "n_platen_facets": int(lattice.platen.sum()),
            "n_kneed_facets": lattice.info.get("n_kneed"),
            "total_cell_area_mm2": float(lattice.cell_area.sum()),
            "specimen_area_mm2": lattice.info.get("specimen_area",
                                                  lattice.width * lattice.height),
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
    near = output_variants(case) if mode == "resume" else None
    with RunDir(out, case.inputs_hash("run"), mode, rank, near) as rd:
        return _run_in(case, rd, rank, progress, allow_large, checkpoint_every)


def output_variants(case: Case) -> dict[str, str]:
    """The run hashes of ``case`` under each other [output] setting, with the setting: a
    --resume across one is named (no number depends on it, but a run's files do)."""
    from .io.output_settings import Output

    variants = {}
    for figures in (True, False):
        for fields in (True, False):
            out = Output(figures, fields)
            if out != case.output:
                variants[dataclasses.replace(case, output=out).inputs_hash("run")] = (
                    f"[output] figures = {str(figures).lower()}, fields = "
                    f"{str(fields).lower()}")
    return variants


def _run_in(case: Case, rd: RunDir, rank: int, progress: bool, allow_large: bool,
            checkpoint_every: int):
    """run_case in its (locked) directory."""
    if rd.checkpoint is not None and rd.checkpoint.get("status") == "finished":
        # resumed when finished: its outputs checked against the checkpoint, repaired
        columns = curve_columns(scene_for(case.require_loading().kind).columns)
        rewritten = rd.restore_finished(columns)
        if rewritten:
            warnings.warn(f"{rd.path}: {', '.join(rewritten)} missing or damaged, rewritten "
                          "from the finished run's checkpoint", LdpmWarning, stacklevel=2)
        return rd.checkpoint["summary"], None, None, rd.checkpoint["rows"]
    # MPI: rank 0 writes; the others generate the same specimen (one seed, one stream)
    zone = growth = None
    if case.model.adaptive:
        meso, lattice, gen, zone, growth = zoned_specimen(
            case, rd.path if rank == 0 else None, progress and rank == 0, allow_large)
    else:
        meso, gen = mesostructure(case, rd.path if rank == 0 else None,
                                  progress and rank == 0, allow_large)
        lattice = tessellate(case, meso, allow_large=allow_large)
    base = {"case": case.name, "seed": case.seed,
            "inputs": {**gen.get("inputs", {}), "lattice": case.inputs_hash("lattice"),
                       "run": rd.run_hash},
            "particles_source": gen.get("particles_source"),
            "tessellation": tessellation_summary(lattice, meso)}
    if zone is not None:
        base["zone"] = zone
    if case.material.law == "elastic":
        summary = {**base, **run_elastic(case, lattice, rd.path), "status": "finished",
                   "complete": True}
        if rank == 0:
            rd.write_summary(summary)
        return summary, meso, lattice, []
    summary, rows = run_nonlinear(case, meso, lattice, rd, base, progress, checkpoint_every,
                                  growth)
    return summary, meso, lattice, rows


def run_elastic(case: Case, lattice, out: Path) -> dict:
    """Elastic run: one linear solve for the case's platen displacement."""
    from .io.results import write_displacements_vtu
    from .mechanics.model import affine_elastic_constants
    from .solvers.linear import blas_library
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
                   "blas": blas_library(),
                   "wall_time_s": {"setup_s": t1 - t0, "solve_s": t2 - t1}}
        if system.assembler.rank == 0 and case.output.fields:
            write_displacements_vtu(out / "displacements.vtu", lattice, sol["q"])
    finally:
        system.destroy()
    return summary
