"""Linear solves by size (issue 33, item 3): IMPL-EX to 20 % post-peak on the paper circles
specimen (seed 1) at 1 x and 4 x its area (150 x 300 and 300 x 600 mm, the same grading and
fraction), each with the default direct LU, with a factorization kept over many matrices
(GMRES on the LU of an earlier matrix, ``-ldpm_lag_iterations``) and with GMRES + GAMG (the
rigid-body near null space attached; ``-ldpm_ksp_rtol 1e-9``), one process, one run each.
Prints a Markdown table: steps, the matrices IMPL-EX built, the factorizations PETSc made,
the Krylov iterations, wall time, peak. A run is capped at ``--cap`` s (marked incomplete).
Run: .venv/bin/python benchmarks/bench_linear_by_size.py [--scales 1,2] [--cap 900]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_schemes import specimen  # noqa: E402

from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.linear import SolverError  # noqa: E402

SOLVERS = {"direct LU (default)": {},
           "kept factorization, lag 30": {"ldpm_lag_iterations": "30"},
           "GMRES + GAMG": {"ldpm_ksp_type": "gmres", "ldpm_pc_type": "gamg",
                            "ldpm_ksp_rtol": "1e-9", "ldpm_ksp_max_it": "500"}}


def run(case, lattice, settings, options: dict) -> str:
    from petsc4py import PETSc

    db = PETSc.Options()
    for k, v in options.items():
        db[k] = v
    try:
        problem = path_problem(case, lattice)
        solver = problem.system.solver
        t0 = time.perf_counter()
        res = follow_path(problem, settings, implex.Settings())
        wall = time.perf_counter() - t0
        row = (f"{problem.system.assembler.n_free} | {len(res.records)} | "
               f"{res.factorizations} | {solver.factorizations} | "
               f"{solver.krylov_iterations} | {wall:.1f} | "
               f"{res.peak_force / lattice.width:.3f} | {res.complete} |")
        problem.destroy()
    except SolverError as exc:
        row = f"- | - | - | - | - | - | - | failed: {exc} |"
    finally:
        for k in options:
            db.delValue(k)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", default="1,2")
    ap.add_argument("--cap", type=float, default=900.0)
    args = ap.parse_args()
    print("| specimen | solver | DOFs | steps | matrices | factorizations | Krylov iterations "
          "| wall (s) | peak (MPa) | complete |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for scale in (float(s) for s in args.scales.split(",")):
        case, lattice, base = specimen(scale=scale)
        settings = replace(base, stop_post_peak=0.2, max_lateral_strain=0.05,
                           max_wall_time=args.cap)
        for name, options in SOLVERS.items():
            print(f"| {scale * scale:g} x ({lattice.n_cells} cells) | {name} | "
                  + run(case, lattice, settings, options), flush=True)


if __name__ == "__main__":
    main()
