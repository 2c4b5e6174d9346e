"""The outputs a nonlinear run draws from its steps: the facet state of every point (MPI:
gathered to rank 0), when a ParaView snapshot is due, and the files of the end (the
collections, crack figures, curve measures)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .files import write_with

ENERGY_TOLERANCE = 0.01   # |energy_residual| a run may leave and still call its energy closed


def finish_outputs(rd, book: dict, meso, lattice, rows, summary: dict, case) -> None:
    """The collections, crack figures and curve measures of a run (stopped or not) in the
    run directory ``rd`` (io.run_dir.RunDir), the files as ``case.output`` asks (the measures
    always); ``case``: its config.Case."""
    from .curves import curve_columns, curve_summary, save_curve_png
    from .plots import save_cracks
    from .results import write_pvd

    entries, snap = book["entries"], book["snap"]
    out = case.output
    if out.fields:
        write_pvd(rd.path / "facets.pvd", entries)
        write_pvd(rd.path / "cells.pvd",
                  [(t, f.replace("_facets", "_cells")) for t, f in entries])
    if lattice.continuum is not None:
        if out.fields:
            write_pvd(rd.path / "continuum.pvd",
                      [(t, f.replace("_facets", "_continuum")) for t, f in entries])
        continuum_report(summary, book, lattice, case)
    if snap["last"][0] is not None:
        segs = lattice.half_segments()
        if out.figures:
            save_cracks(rd.path / "cracks.png",
                        [(meso, segs, snap["peak"][2], f"peak (step {snap['peak'][1]})"),
                         (meso, segs, snap["last"][1], f"end (step {snap['last'][0]})")])
        write_with(rd.path / "cracks.npz", lambda t: np.savez_compressed(
            t, segments=segs, peak=snap["peak"][2], end=snap["last"][1]))
    if len(rows) > 1:
        from ..scenes import scene_for

        load = case.require_loading()
        scene = scene_for(load.kind)
        if out.figures:
            save_curve_png(rd.path / "curve.png", rows, f"{case.name} ({load.kind})",
                           getattr(scene, "curve_plot", None), curve_columns(scene.columns))
        measures = curve_summary(rows, case.solver.path.stop_post_peak or 0.2)
        if hasattr(scene, "curve_measures"):
            measures = scene.curve_measures(measures, rows, load, lattice.width,
                                            lattice.height)
        summary.update(measures)
        # the run says where it is not exact (docs/solvers.md, "Step schemes")
        summary["energy_closed"] = abs(summary["energy_residual"]) <= ENERGY_TOLERANCE
        if not summary["energy_closed"]:
            summary["failures"].append(
                f"energy residual {summary['energy_residual']:+.2%} of the external work, "
                f"over {ENERGY_TOLERANCE:.0%}")
    else:
        summary.update({"peak_stress": None, "strain_at_peak": None, "peak_passed": False})


def continuum_report(summary: dict, book: dict, lattice, case) -> None:
    """What a run with a continuum says of it (summary.json's ``zone``): its largest
    principal stress over the run (of the stress averaged over d_max, the zone's measure:
    ElasticRegion.max_principal) against the facets' tensile strength, and a note among
    the failures where it passed ``[model] threshold`` x that strength, the stress the zone
    was chosen to keep the continuum below (the continuum stayed elastic there, which
    concrete would not have)."""
    s1, step = book.get("continuum_max", (float("nan"), None))
    strength = case.material.params.sigma_t
    zone = summary.setdefault("zone", {})
    zone.update({"continuum_max_principal_MPa": float(s1), "continuum_max_step": step,
                 "continuum_max_over_sigma_t": float(s1 / strength)})
    if s1 > case.model.threshold * strength:
        summary.setdefault("failures", []).append(
            f"the continuum's largest principal stress {s1:.3g} MPa (step {step}) passed "
            f"[model] threshold x sigma_t = {case.model.threshold * strength:.3g} MPa: it "
            "stayed elastic where the zone assumed it would not need to crack")


def whole_state(system, state):
    """The facet state of every point (on rank 0; None on the others under MPI)."""
    asm = system.assembler
    if asm.size == 1:
        return state
    parts = {f.name: asm.gather_points(getattr(state, f.name))
             for f in dataclasses.fields(state)}
    if asm.rank != 0:
        return None
    parts["yielded"] = parts["yielded"].astype(bool)
    return type(state)(**parts)


def snapshot_due(rec, snap: dict, lattice) -> bool:
    """A ParaView snapshot at the first step and then wherever the stress (by 5 % of the
    peak so far), the axial or the lateral strain (by 5 % of its value, at least 1e-5)
    moved since the last one: one to two hundred files however short the steps are (every
    5th step wrote 7600 files for a 19 000-step run; at 2 % a paper specimen's 8082 steps
    wrote 410 pairs, 224 MB and ~10 % of its run time, most of them for the stress's
    saw-tooth on a friction plateau; at 5 %, 147)."""
    now = (rec.force / lattice.width, rec.displacement / lattice.height, rec.gauge / lattice.width)
    last = snap.get("written")
    peak = max(snap.get("peak_stress", 0.0), now[0])
    snap["peak_stress"] = peak
    due = last is None or (abs(now[0] - last[0]) >= 0.05 * peak
                           or any(abs(a - b) >= max(0.05 * abs(a), 1e-5)
                                  for a, b in zip(now[1:], last[1:])))
    if due:
        snap["written"] = now
    return due
