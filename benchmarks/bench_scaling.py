"""Cost against size (issue 33, item 4): the paper circles specimen (seed 1, 4-9.5 mm, 36 %)
at 1, 4, 16, ... x its area (150 x 300 mm scaled by 1, 2, 4, ...), in uniaxial compression
between frictionless platens with the lateral gauge, each scheme in its own process (its
memory is its own): generation and tessellation times, then

- explicit dynamics (the defaults: 15 axial periods per permil, 1 % damping) to 0.9 x its
  peak after it: time to its peak, steps;
- IMPL-EX (the defaults, the study's lateral control) to 20 % post-peak: time to its peak
  and to the end, steps, factorizations;

with the process's peak resident memory. A run is capped at ``--cap`` s (then marked
incomplete). Prints one JSON line a run, then a Markdown table with the ratio IMPL-EX to 20 %
post-peak / explicit to its peak, and writes docs/figures/scaling.png (time against DOFs,
log-log, with fitted exponents) if ``--figure``.
Run: .venv/bin/python benchmarks/bench_scaling.py [--scales 1,2,4] [--cap 1800] [--figure];
one run alone: ... --one 13.5 implex --stop-post-peak 0.9 (about 10^5 cells, to just past
its peak). ``--mpi 4,8``: IMPL-EX to 0.9 x its peak after it on one rank, then on two
(``mpiexec -n 2``, one after the other: each has the machine), with the speed-up and the
two curves' agreement (peak, steps, the largest stress difference at a common step up to
the one rank's peak and over all). ``--packages 4,8``: IMPL-EX to 0.9 x its peak after it
on one rank with PETSc's own LU (AMD) and with MUMPS, one after the other (the threshold
``small_system()`` of solvers/linear.py). ``--one SCALE implex --bands``: where the run's time
went, before the peak and by the lowest load since it (``load_bands``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _summed_over_ranks(value: float) -> float:
    """``value`` summed over the MPI ranks of PETSc's world (no mpi4py needed)."""
    from petsc4py import PETSc

    v = PETSc.Vec().createMPI((1, PETSc.DECIDE), comm=PETSc.COMM_WORLD)
    v.setValue(v.getOwnershipRange()[0], value)
    v.assemble()
    total = v.sum()
    v.destroy()
    return float(total)


def band_masks(records, edges, before: str = "pre-peak") -> list[tuple]:
    """The records' bands, as (name, mask): before the peak (named ``before``), then by the
    lowest load reached since it, x the peak, between the descending ``edges`` (1.0 first:
    that band takes the peak's own load too)."""
    import numpy as np

    force = np.array([r.force for r in records])
    k = int(np.argmax(force))
    lowest = np.minimum.accumulate(np.where(np.arange(len(force)) > k, force, np.inf))
    ratio = lowest / force[k]                  # (inf before the peak)
    post = np.isfinite(ratio)
    return [(before, ~post)] + [
        (f"{hi:.1f}-{lo:.1f}", post & (ratio >= lo) & ((ratio < hi) | (hi == 1.0)))
        for hi, lo in zip(edges[:-1], edges[1:])]


def load_bands(records, times, facts, tolerance: float = 0.01) -> list[dict]:
    """Where a run's time went: before the peak, then by the lowest load reached since it
    (x the peak: 1-0.9, 0.9-0.8, ...), each band's steps, wall time, factorizations, marked
    steps and the marked ones in balance (out-of-balance within ``tolerance``: the law's
    jumps and the energy rule's, not a failed balance). ``times``, ``facts``: the wall time
    and the solver's factorizations at each record."""
    import numpy as np

    dt = np.diff(np.r_[0.0, times])
    df = np.diff(np.r_[0, facts])
    jump = np.array([r.jump for r in records])
    balanced = jump & (np.array([r.out_of_balance for r in records]) <= tolerance)
    masks = band_masks(records, np.round(np.arange(1.0, 0.0, -0.1), 1))
    out = []
    for name, m in masks:
        if m.any():
            out.append({"band": name, "steps": int(m.sum()), "wall_s": float(dt[m].sum()),
                        "factorizations": int(df[m].sum()), "marked": int(jump[m].sum()),
                        "marked_in_balance": int(balanced[m].sum())})
    return out


def bands_table(r: dict) -> None:
    print("| load band (x the peak) | steps | wall (s) | ms a step | factorizations a step | "
          "marked | of them in balance |")
    print("|---|---|---|---|---|---|---|")
    for b in r["bands"]:
        n = b["steps"]
        print(f"| {b['band']} | {n} | {b['wall_s']:.1f} | {1e3 * b['wall_s'] / n:.0f} | "
              f"{b['factorizations'] / n:.2f} | {b['marked']} | {b['marked_in_balance']} |")


def one(scale: float, scheme: str, cap: float, stop: float | None = None,
        curve: bool = False) -> dict:
    """One run in this process (or in each rank of an mpiexec): its JSON record, to ``stop``
    x its peak after it (None: IMPL-EX to 0.2, with its ``load_bands``; explicit dynamics to
    0.9) or to the 5 % lateral stop, and the lowest load after the peak over the peak;
    ``curve``: with the stress at every step."""
    import numpy as np
    from petsc4py import PETSc

    from ldpm_implicit.config import Case
    from ldpm_implicit.geometry import generate_mesostructure
    from ldpm_implicit.pipeline import path_problem
    from ldpm_implicit.solvers import explicit_dynamics, implex
    from ldpm_implicit.solvers.driver import follow_path
    from ldpm_implicit.solvers.path import PathSettings
    from ldpm_implicit.tessellation import tessellate

    case = Case.load(ROOT / "cases" / "paper_circles.toml",
                     {"loading.kind": "compression", "loading.platens": "frictionless",
                      "specimen.width": 150.0 * scale, "specimen.height": 300.0 * scale})
    t0 = time.perf_counter()
    meso, _ = generate_mesostructure(case)
    t_gen = time.perf_counter() - t0
    t0 = time.perf_counter()
    lattice = tessellate(case, meso)
    t_tess = time.perf_counter() - t0
    problem = path_problem(case, lattice)
    stamps, facts = [], []
    explicit = scheme == "explicit_dynamics"
    if stop is None:
        stop = 0.9 if explicit else 0.2
    settings = PathSettings(control="indirect", stop_post_peak=stop,
                            max_steps=10**6 if explicit else 20000, max_lateral_strain=0.05,
                            max_wall_time=cap)
    own = explicit_dynamics.Settings() if explicit else implex.Settings()
    t0 = time.perf_counter()
    solver = problem.system.solver

    def on_step(*_):
        stamps.append(time.perf_counter() - t0)
        facts.append(solver.factorizations)

    res = follow_path(problem, settings, own, on_step=on_step)
    wall = time.perf_counter() - t0
    force = np.array([r.force for r in res.records])
    k = int(np.argmax(force)) if len(force) else 0
    out = {"scale": scale, "area_factor": scale * scale, "scheme": scheme,
           "cells": lattice.n_cells, "dofs": int(problem.system.assembler.n_free),
           "generation_s": t_gen, "tessellation_s": t_tess, "wall_s": wall,
           "to_peak_s": stamps[k] if stamps else None,
           "steps": res.iterations if explicit else len(res.records),
           "factorizations": res.factorizations,
           "lu_factorizations": problem.system.solver.factorizations,
           "peak_MPa": float(force.max() / lattice.width) if len(force) else None,
           "lowest_after_peak": float(force[k:].min() / force[k]) if len(force) else None,
           # the lateral gauge's expansion over the width, at the peak and at the end
           "lateral_strain_peak": res.records[k].gauge / lattice.width if len(force) else None,
           "lateral_strain_end": res.records[-1].gauge / lattice.width if len(force) else None,
           "complete": res.complete, "stop": res.stop_reason,
           "ranks": PETSc.COMM_WORLD.getSize(),
           # every rank's peak resident memory, summed (each holds the whole lattice)
           "max_rss_GB": _summed_over_ranks(
               resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)}
    if not explicit and len(force):
        out["bands"] = load_bands(res.records, stamps, facts, own.tolerance)
    if curve:
        out["stress_MPa"] = (force / lattice.width).tolist()
    problem.destroy()
    return out


def to_20(r: dict) -> bool:
    """A run meant to go to 20 % post-peak (not one stopped just past its peak)."""
    return "20%" in r["stop"] or not r["complete"]


def table(rows: list[dict]) -> None:
    print("| area | cells | DOFs | generation (s) | tessellation (s) | explicit: steps | to its "
          "peak (s) | IMPL-EX: steps | factorizations | to its peak (s) | to 20 % post-peak "
          "(s) | IMPL-EX to 20 % / explicit to its peak | to the peak / explicit's | memory "
          "explicit / IMPL-EX (GB) | peaks explicit / IMPL-EX (MPa) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for a in sorted({r["area_factor"] for r in rows}):
        e = next(r for r in rows if r["area_factor"] == a and r["scheme"] != "implex")
        i = next(r for r in rows if r["area_factor"] == a and r["scheme"] == "implex")
        print(f"| {a:g} x | {e['cells']} | {e['dofs']} | {e['generation_s']:.1f} | "
              f"{e['tessellation_s']:.1f} | {e['steps']} | {e['to_peak_s']:.1f} | "
              f"{i['steps']} | {i['factorizations']} | {i['to_peak_s']:.1f} | "
              + (f"{i['wall_s']:.1f}{'' if i['complete'] else ' (incomplete)'} | "
                 f"{i['wall_s'] / e['to_peak_s']:.2f} | " if to_20(i) else
                 f"(run to 0.9 x its peak after it: {i['wall_s']:.1f}) | - | ")
              + f"{i['to_peak_s'] / e['to_peak_s']:.2f} | "
              f"{e['max_rss_GB']:.2f} / {i['max_rss_GB']:.2f} | "
              f"{e['peak_MPa']:.2f} / {i['peak_MPa']:.2f} |")


# every run's environment: mpiexec allowed as root, one OpenMP thread a process
RUN_ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMP_NUM_THREADS": "1"}


def one_command(scale: str, scheme: str, cap: float, *extra: str) -> list[str]:
    """This script's ``--one`` run as a command line."""
    return [sys.executable, __file__, "--one", scale, scheme, "--cap", str(cap), *extra]


def _launch(cmd: list[str], label: str, petsc_options: str = "") -> dict | None:
    """Run ``cmd`` (a ``--one`` run, perhaps under mpiexec) in a process of its own: its
    JSON record, printed without its stresses; None (said, with ``label``) if it failed."""
    env = {**RUN_ENV, "PETSC_OPTIONS": petsc_options} if petsc_options else RUN_ENV
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    line = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
    if done.returncode != 0 or not line.startswith("{"):
        print(f"{label}: failed ({done.stderr.strip()[-300:]})", flush=True)
        return None
    r = json.loads(line)
    print(json.dumps({k: v for k, v in r.items() if k != "stress_MPa"}), flush=True)
    return r


def mpi_pair(scale: str, cap: float) -> list[dict]:
    """IMPL-EX at ``scale`` to 0.9 x its peak after it on one rank, then on two."""
    run = one_command(scale, "implex", cap, "--stop-post-peak", "0.9", "--curve")
    rows = [_launch(run, f"scale {scale}, 1 rank"),
            _launch(["mpiexec", "-n", "2"] + run, f"scale {scale}, 2 ranks")]
    return [r for r in rows if r is not None]


PACKAGES = {"petsc (amd)": "-ldpm_pc_factor_mat_solver_type petsc "
                           "-ldpm_pc_factor_mat_ordering_type amd",
            "mumps": "-ldpm_pc_factor_mat_solver_type mumps"}


def package_rows(scale: str, cap: float) -> list[dict]:
    """IMPL-EX at ``scale`` to 0.9 x its peak after it with each factor package."""
    run = one_command(scale, "implex", cap, "--stop-post-peak", "0.9")
    rows = []
    for name, options in PACKAGES.items():
        r = _launch(run, f"scale {scale}, {name}", options)
        if r is not None:
            rows.append({**r, "package": name})
    return rows


def package_table(rows: list[dict]) -> None:
    print("| area | DOFs | factor package | to its peak (s) | to 0.9 x after it (s) | steps | "
          "factorizations | peak (MPa) | memory (GB) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['area_factor']:g} x | {r['dofs']} | {r['package']} | "
              f"{r['to_peak_s']:.1f} | {r['wall_s']:.1f} | {r['steps']} | "
              f"{r['factorizations']} | {r['peak_MPa']:.4f} | {r['max_rss_GB']:.2f} |")


def mpi_table(rows: list[dict]) -> None:
    import numpy as np

    print("| area | DOFs | ranks | to its peak (s) | to 0.9 x after it (s) | speed-up (to "
          "the peak / whole) | steps | factorizations | peak (MPa) | peak difference | "
          "largest stress difference: to the peak, all common steps | memory (GB, all "
          "ranks) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for a in sorted({r["area_factor"] for r in rows}):
        one_rank = next((r for r in rows if r["area_factor"] == a and r["ranks"] == 1), None)
        for r in sorted((r for r in rows if r["area_factor"] == a), key=lambda r: r["ranks"]):
            against = one_rank is not None and r is not one_rank
            if against:
                s1, s2 = np.array(one_rank["stress_MPa"]), np.array(r["stress_MPa"])
                n = min(len(s1), len(s2))
                k = int(np.argmax(s1)) + 1
            print(f"| {a:g} x | {r['dofs']} | {r['ranks']} | {r['to_peak_s']:.1f} | "
                  f"{r['wall_s']:.1f}{'' if r['complete'] else ' (incomplete)'} | "
                  + (f"{one_rank['to_peak_s'] / r['to_peak_s']:.2f} / "
                     f"{one_rank['wall_s'] / r['wall_s']:.2f} | " if against else "- | ")
                  + f"{r['steps']} | {r['factorizations']} | {r['peak_MPa']:.3f} | "
                  + (f"{r['peak_MPa'] / one_rank['peak_MPa'] - 1:+.2e} | "
                     f"{np.abs(s1[:k] - s2[:k]).max():.1e} MPa ({k} steps), "
                     f"{np.abs(s1[:n] - s2[:n]).max():.1e} MPa ({n}) |" if against
                     else "- | - |")
                  + f" {r['max_rss_GB']:.2f} |")


def figure(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    series = {"generation": [(r["dofs"], r["generation_s"]) for r in rows
                             if r["scheme"] == "implex"],
              "tessellation": [(r["dofs"], r["tessellation_s"]) for r in rows
                               if r["scheme"] == "implex"],
              "explicit to its peak": [(r["dofs"], r["to_peak_s"]) for r in rows
                                       if r["scheme"] != "implex"],
              "IMPL-EX to its peak": [(r["dofs"], r["to_peak_s"]) for r in rows
                                      if r["scheme"] == "implex"],
              "IMPL-EX to 20 % post-peak": [(r["dofs"], r["wall_s"]) for r in rows
                                            if r["scheme"] == "implex" and to_20(r)]}
    incomplete = {r["dofs"] for r in rows if r["scheme"] == "implex" and not r["complete"]}
    for name, pts in series.items():
        x, y = np.array(sorted(pts)).T
        # a run stopped at the wall cap is a lower bound: drawn open, not fitted
        whole = np.array([not (name.endswith("post-peak") and d in incomplete) for d in x])
        slope = (np.polyfit(np.log(x[whole]), np.log(y[whole]), 1)[0] if whole.sum() > 1
                 else float("nan"))
        (line,) = ax.loglog(x[whole], y[whole], "o-", label=f"{name} (exponent {slope:.2f})")
        if not whole.all():
            ax.loglog(x, y, ":", color=line.get_color())
            ax.loglog(x[~whole], y[~whole], "o", mfc="none", color=line.get_color(),
                      label="... stopped at the wall cap (a lower bound)")
    ax.set_xlabel("degrees of freedom")
    ax.set_ylabel("wall time (s)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "figures" / "scaling.png", dpi=150)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", default="1,2,4")
    ap.add_argument("--cap", type=float, default=1800.0)
    ap.add_argument("--figure", action="store_true")
    ap.add_argument("--rows", default=None,
                    help="a file of this script's JSON lines: table and figure from them")
    ap.add_argument("--one", nargs=2, metavar=("SCALE", "SCHEME"),
                    help="one run in this process, e.g. --one 13.5 implex (10^5 cells)")
    ap.add_argument("--stop-post-peak", type=float, default=None,
                    help="with --one: the run's stop, x its peak after it (IMPL-EX 0.2, "
                         "explicit dynamics 0.9)")
    ap.add_argument("--curve", action="store_true", help="with --one: the stresses too")
    ap.add_argument("--bands", action="store_true",
                    help="with --one (IMPL-EX): a table of where its time went, by load band")
    ap.add_argument("--mpi", default=None, metavar="SCALES",
                    help="IMPL-EX on 1 and on 2 MPI ranks at these scales, e.g. 4,8")
    ap.add_argument("--packages", default=None, metavar="SCALES",
                    help="IMPL-EX with PETSc's LU and with MUMPS at these scales")
    args = ap.parse_args()
    if args.one:
        from petsc4py import PETSc

        r = one(float(args.one[0]), args.one[1], args.cap, args.stop_post_peak, args.curve)
        if PETSc.COMM_WORLD.getRank() == 0:
            print(json.dumps(r))
            if args.bands and "bands" in r:
                bands_table(r)
        return
    if args.mpi:
        mpi_table([r for scale in args.mpi.split(",") for r in mpi_pair(scale, args.cap)])
        return
    if args.packages:
        package_table([r for scale in args.packages.split(",")
                       for r in package_rows(scale, args.cap)])
        return
    if args.rows:
        rows = [json.loads(line) for line in Path(args.rows).read_text().splitlines()
                if line.startswith("{")]
        table(rows)
        if args.figure:
            figure(rows)
        return
    rows = []
    for scale in args.scales.split(","):
        for scheme in ("explicit_dynamics", "implex"):
            r = _launch(one_command(scale, scheme, args.cap), f"scale {scale} {scheme}")
            if r is not None:
                rows.append(r)
    table(rows)
    if args.figure:
        figure(rows)


if __name__ == "__main__":
    main()
