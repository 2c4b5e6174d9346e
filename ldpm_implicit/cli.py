"""The ``ldpm`` command. A user's mistake (CaseError) prints one line and exits with 2."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .errors import CaseError
from .solvers.linear import SolverError


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n")


def generate_case(case_path: Path, out: Path, progress: bool = True) -> dict:
    """``ldpm generate`` for one case: particles.csv, summary.json, mesostructure.png/.vtu."""
    from .config import read_case
    from .geometry import generate_mesostructure
    from .io.particles import write_particles
    from .io.plots import save_mesostructure
    from .io.vtk import write_mesostructure_vtu

    case = read_case(case_path)
    meso, times = generate_mesostructure(case, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    write_particles(out / "particles.csv", meso)
    save_mesostructure(out / "mesostructure.png", meso, case.name)
    write_mesostructure_vtu(out / "mesostructure.vtu", meso)
    times["output_s"] = time.perf_counter() - t0
    sieves = meso.sieves
    summary = {
        "case": case.name,
        "particles_source": "generated",
        "seed": case.seed,
        "n_particles": meso.n,
        "fraction_target": case.aggregates.fraction,
        "fraction_actual": meso.fraction,
        "grading_2d": "mass fractions passing taken as area fractions of the section",
        "intervals": [
            {"d_lo_mm": float(sieves[k]), "d_hi_mm": float(sieves[k + 1]),
             "area_target_mm2": float(meso.target_area[k]),
             "area_actual_mm2": float(meso.interval_area()[k]),
             "n_particles": int((meso.interval == k).sum())}
            for k in range(len(sieves) - 1)],
        "wall_time_s": times,
    }
    _write_json(out / "summary.json", summary)
    return {"case": case, "meso": meso, "summary": summary}


def mesostructure_for(case_path: Path, out: Path, progress: bool = True):
    """The case's mesostructure: read from out/particles.csv when ``ldpm generate`` wrote it
    for the same case and seed, else generated (and its outputs written to out)."""
    from .config import read_case
    from .io.particles import read_particles

    case = read_case(case_path)
    summary = out / "summary.json"
    if (out / "particles.csv").exists() and summary.exists():
        s = json.loads(summary.read_text())
        if s.get("case") == case.name and s.get("seed") == case.seed:
            meso = read_particles(out / "particles.csv", case.specimen.width,
                                  case.specimen.height)
            return case, meso, s
    res = generate_case(case_path, out, progress)
    return case, res["meso"], res["summary"]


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


def cmd_tessellate(args: argparse.Namespace) -> int:
    from .io.lattice_io import write_cells_vtu, write_facets_csv, write_facets_vtu
    from .io.plots import save_tessellation
    from .tessellation import tessellate

    out = Path(args.output)
    case, meso, gen = mesostructure_for(Path(args.case), out, progress=not args.quiet)
    lattice = tessellate(case, meso)
    write_facets_csv(out / "facets.csv", lattice)
    write_cells_vtu(out / "cells.vtu", lattice)
    write_facets_vtu(out / "facets.vtu", lattice)
    summary = dict(gen)
    summary["tessellation"] = tessellation_summary(lattice, meso)
    lattices, titles = [lattice], [f"{lattice.method} cells"]
    if args.compare:
        other = tessellate(case, meso, "classic" if lattice.method == "grid" else "grid")
        summary["compare"] = tessellation_summary(other, meso)
        lattices, titles = [other, lattice], [f"{other.method} cells", f"{lattice.method} cells"]
    save_tessellation(out / "tessellation.png", meso, lattices, titles)
    _write_json(out / "summary.json", summary)
    t = summary["tessellation"]
    print(f"{case.name}: {t['method']} h = {t['spacing_mm']} mm, {t['n_facets']} facets, "
          f"containment min {t['containment_min']:.4f}, {t['wall_time_s']:.2f} s -> {out}")
    return 0


def run_elastic(case, meso, lattice, out: Path) -> dict:
    """Elastic run: one linear solve for the case's platen displacement."""
    import dataclasses

    from .io.results import write_displacements_vtu
    from .mechanics.model import affine_elastic_constants, build_model
    from .solvers.static import apparent_elastic, elastic_solution, make_system

    load = case.require_loading()
    t0 = time.perf_counter()
    model = build_model(lattice, case.material.params, load.loading(), elastic=True,
                        volumetric=case.material.volumetric)
    system = make_system(model, case.solver.petsc_options)
    t1 = time.perf_counter()
    sol = elastic_solution(system, load.displacement)
    t2 = time.perf_counter()
    app = apparent_elastic(lattice, sol["q"], sol["f"], model)
    summary = {"law": "elastic", "loading": dataclasses.asdict(load), **app,
               **affine_elastic_constants(lattice, case.material.params),
               "n_dofs": int(system.assembler.n_free), "n_facets": lattice.n_facets,
               "n_particles": lattice.n_cells, "solver": system.solver.description,
               "wall_time_s": {"setup_s": t1 - t0, "solve_s": t2 - t1}}
    write_displacements_vtu(out / "displacements.vtu", lattice, sol["q"])
    system.destroy()
    return summary


def cmd_run(args: argparse.Namespace) -> int:
    from .tessellation import tessellate

    if args.petsc_options:
        from petsc4py import PETSc

        PETSc.Options().insertString(args.petsc_options)
    out = Path(args.output)
    case, meso, gen = mesostructure_for(Path(args.case), out, progress=not args.quiet)
    case.require_loading()
    lattice = tessellate(case, meso)
    base = {"case": case.name, "seed": case.seed,
            "tessellation": tessellation_summary(lattice, meso)}
    if case.material.law != "elastic":
        summary = {**base, **run_nonlinear(case, meso, lattice, out, progress=not args.quiet)}
        _write_json(out / "summary.json", summary)
        exact = ""
        if summary.get("energy_residual") is not None:
            mob = summary.get("max_out_of_balance")
            exact = (f"; out of balance <= {mob:.2%}" if mob is not None else "") + (
                f", {summary['jump_steps']} marked jumps, energy residual "
                f"{summary['energy_residual']:+.2%}")
        print(f"{case.name}: peak {summary['peak_stress']:.2f} MPa at strain "
              f"{summary['strain_at_peak']:.2e}, {summary['steps']} steps, "
              f"{summary['iterations']} iterations, {summary['wall_time_s']:.1f} s; "
              f"{summary['stop_reason']}{exact} -> {out}")
        return 0
    if case.require_loading().displacement <= 0:
        raise CaseError("[loading] displacement: an elastic run needs a value > 0 (mm)")
    summary = {**base, **run_elastic(case, meso, lattice, out)}
    _write_json(out / "summary.json", summary)
    print(f"{case.name}: E_apparent = {summary['E_apparent']:.0f} MPa, nu_apparent = "
          f"{summary['nu_apparent']:.3f}, {summary['n_dofs']} DOFs, {summary['solver']} -> {out}")
    return 0


ENERGY_TOLERANCE = 0.01   # |energy_residual| a run may leave and still call its energy closed


def run_nonlinear(case, meso, lattice, out: Path, progress: bool = True) -> dict:
    """LDPM run along the load path: curve.csv, curve.png; converged steps are written even
    when the path following stops early (the stop reason says why)."""
    import dataclasses

    from .cases_lib import lateral_gauge
    from .io.curves import curve_rows, curve_summary, save_curve_png, write_curve
    from .io.plots import save_cracks
    from .io.results import facet_fields, write_displacements_vtu, write_facet_fields_vtu, write_pvd
    from .mechanics.model import build_model, force_controlled
    from .solvers.driver import PathSettings, follow_path
    from .solvers.explicit_dynamics import DynamicsSettings, lumped_masses
    from .solvers.implex import ImplexSettings
    from .solvers.newton import NewtonSettings
    from .solvers.static import make_system

    load = case.require_loading()
    sc = case.solver
    t0 = time.perf_counter()
    model = force_controlled(build_model(lattice, case.material.params, load.loading(),
                                         volumetric=case.material.volumetric))
    system = make_system(model, sc.petsc_options)
    lateral = lateral_gauge(lattice, case.aggregates.d_max)
    settings = PathSettings(control=sc.control, arc_length=sc.arc_length,
                            initial_strain_step=sc.initial_strain_step, max_steps=sc.max_steps,
                            stop_post_peak=sc.stop_post_peak,
                            max_axial_strain=sc.max_axial_strain,
                            max_wall_time=sc.max_wall_time,
                            explicit_tolerance=sc.explicit_tolerance,
                            extrapolate=sc.extrapolate,
                            relaxation_steps=sc.relaxation_steps,
                            relaxation_viscosity=sc.relaxation_viscosity,
                            newton=NewtonSettings(newton=sc.newton, softening=sc.softening),
                            scheme=sc.scheme,
                            implex=ImplexSettings(tolerance=sc.implex_tolerance,
                                                  target=sc.implex_target),
                            dynamics=DynamicsSettings(damping=sc.damping,
                                                      periods_per_permil=sc.periods_per_permil))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc=case.name, unit="step", disable=None)
    series = out / "series"
    series.mkdir(parents=True, exist_ok=True)
    entries: list[tuple[float, str]] = []
    snap = {"peak": (-np.inf, None, None), "last": (None, None)}

    def on_step(rec, q, state):
        if bar is not None:
            bar.update()
            bar.set_postfix_str(f"P={rec.force:.4g} N/mm, stress={rec.force / lattice.width:.3g}"
                                f" MPa, it={rec.iterations}, {rec.control}")
        fields = facet_fields(model, lattice, state)
        if rec.force >= snap["peak"][0]:
            snap["peak"] = (rec.force, rec.step, fields["crack_opening"])
        snap["last"] = (rec.step, fields["crack_opening"])
        if _snapshot_due(rec, snap, lattice):    # a time series for ParaView
            name = f"step_{rec.step:05d}"
            write_facet_fields_vtu(series / f"{name}_facets.vtu", lattice, fields)
            write_displacements_vtu(series / f"{name}_cells.vtu", lattice, q)
            entries.append((rec.displacement / lattice.height, f"series/{name}_facets.vtu"))

    try:
        res = follow_path(system, settings, lattice.height, lattice.width, gauge=lateral,
                          lateral=lateral, on_step=on_step,
                          masses=lumped_masses(lattice, settings.dynamics.density))
    finally:
        if bar is not None:
            bar.close()
    write_pvd(out / "facets.pvd", entries)
    write_pvd(out / "cells.pvd", [(t, f.replace("_facets", "_cells")) for t, f in entries])
    if snap["last"][0] is not None:
        segs = lattice.half_segments()
        save_cracks(out / "cracks.png",
                    [(meso, segs, snap["peak"][2], f"peak (step {snap['peak'][1]})"),
                     (meso, segs, snap["last"][1], f"end (step {snap['last'][0]})")])
        np.savez_compressed(out / "cracks.npz", segments=segs, peak=snap["peak"][2],
                            end=snap["last"][1])
    rows = curve_rows(res.records, lattice.height, lattice.width)
    summary = {"law": "ldpm", "loading": dataclasses.asdict(load), "control": sc.control,
               "scheme": sc.scheme, "complete": res.complete,
               "factorizations": res.factorizations,
               "n_particles": lattice.n_cells, "n_facets": lattice.n_facets,
               "n_dofs": int(system.assembler.n_free), "solver": system.solver.description,
               "steps": len(rows), "iterations": res.iterations,
               "loose_steps": res.loose_steps, "stop_reason": res.stop_reason,
               "failures": [f"step {k}: {m}" for k, m in res.failures[-20:]],
               "wall_time_s": time.perf_counter() - t0}
    if rows:
        write_curve(out / "curve.csv", rows)
        save_curve_png(out / "curve.png", rows, f"{case.name} ({load.kind})")
        summary.update(curve_summary(rows, sc.stop_post_peak or 0.2))
        # the run says where it is not exact (docs/solvers.md, "Step schemes")
        summary["energy_closed"] = abs(summary["energy_residual"]) <= ENERGY_TOLERANCE
        if not summary["energy_closed"]:
            summary["failures"].append(
                f"energy residual {summary['energy_residual']:+.2%} of the external work, "
                f"over {ENERGY_TOLERANCE:.0%}")
    else:
        summary.update({"peak_stress": None, "strain_at_peak": None, "complete": False})
    system.destroy()
    return summary


def _snapshot_due(rec, snap: dict, lattice) -> bool:
    """A ParaView snapshot at the first step and then wherever the stress (by 2 % of the
    peak so far), the axial or the lateral strain (by 2 % of its value, at least 1e-5)
    moved since the last one: a few hundred files however short the steps are (every 5th
    step wrote 7600 files for a 19 000-step run)."""
    now = (rec.force / lattice.width, rec.displacement / lattice.height, rec.gauge / lattice.width)
    last = snap.get("written")
    peak = max(snap.get("peak_stress", 0.0), now[0])
    snap["peak_stress"] = peak
    due = last is None or (abs(now[0] - last[0]) >= 0.02 * peak
                           or any(abs(a - b) >= max(0.02 * abs(a), 1e-5)
                                  for a, b in zip(now[1:], last[1:])))
    if due:
        snap["written"] = now
    return due


def cmd_generate(args: argparse.Namespace) -> int:
    out = Path(args.output)
    results = []
    for path in args.cases:
        target = out if len(args.cases) == 1 else out / Path(path).stem
        res = generate_case(Path(path), target, progress=not args.quiet)
        s = res["summary"]
        print(f"{res['case'].name}: {s['n_particles']} particles, fraction "
              f"{s['fraction_actual']:.4f} (target {s['fraction_target']:.4f}), "
              f"placement {s['wall_time_s']['placement_s']:.2f} s -> {target}")
        results.append(res)
    if len(results) > 1:
        from .io.plots import save_mesostructure_grid

        save_mesostructure_grid(out / "mesostructures.png", [r["meso"] for r in results],
                                [r["case"].name for r in results])
    return 0


def cmd_facet_path(args: argparse.Namespace) -> int:
    from .mechanics.facet_path import drive, read_path, write_output
    from .mechanics.params import FacetParams, read_params

    params = read_params(args.params) if args.params else FacetParams()
    out = drive(params, args.length, read_path(args.path))
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    write_output(args.output, out)
    print(f"{len(out['sigma_N'])} steps -> {args.output}")
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from .study import run_study

    res = run_study(args.study, args.output)
    print(f"study: {res['ran']} specimens run, {res['skipped']} already done, "
          f"{len(res['failed'])} failed -> {args.output}")
    return 0 if not res["failed"] else 3


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ldpm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate and place the aggregates of case files")
    g.add_argument("cases", nargs="+", help="case file(s) (TOML)")
    g.add_argument("-o", "--output", required=True, help="output directory")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=cmd_generate)
    t = sub.add_parser("tessellate", help="cells and facets of a case (generates if needed)")
    t.add_argument("case", help="case file (TOML)")
    t.add_argument("-o", "--output", required=True, help="output directory")
    t.add_argument("--compare", action="store_true",
                   help="also the other method (classic vs grid), side by side")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_tessellate)
    r = sub.add_parser("run", help="load a specimen (generates and tessellates as needed)")
    r.add_argument("case", help="case file (TOML) with a [loading] section")
    r.add_argument("-o", "--output", required=True, help="output directory")
    r.add_argument("--petsc-options", default="",
                   help='PETSc options, e.g. "-ldpm_ksp_type cg -ldpm_pc_type gamg"')
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    st = sub.add_parser("study", help="families x seeds in parallel processes (resumable)")
    st.add_argument("study", help="study file (TOML)")
    st.add_argument("-o", "--output", required=True, help="output directory")
    st.set_defaults(func=cmd_study)
    f = sub.add_parser("facet-path", help="drive one facet along a total-strain path")
    f.add_argument("--params", help="parameter file ([material] table; default: Table 1)")
    f.add_argument("--path", required=True, help="CSV with header eps_N,eps_T,eps_V")
    f.add_argument("--length", type=float, required=True, help="strut length l_ij (mm)")
    f.add_argument("-o", "--output", required=True, help="output CSV")
    f.set_defaults(func=cmd_facet_path)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CaseError as exc:
        print(f"ldpm: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"ldpm: solver error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
