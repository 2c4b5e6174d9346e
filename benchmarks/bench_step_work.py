"""Issue 33's item 2, second half: a step's work beside its factorization. IMPL-EX at its
defaults to 20 % post-peak on the speed benchmark's specimen (bench_schemes.specimen: the
paper circles specimen, seed 1, frictionless platens, lateral control), ``--rounds`` runs in
one process after an untimed warm-up, each from the same lattice.

Each run's path time is split into the linear solver's (``LinearSolver.solve``: the
numeric factorization where the matrix changed, its back-substitutions and the
backward-error check) and everything else (the law's evaluations, the tangent's values,
the linear law, the bookkeeping and energies). Prints one Markdown row a run: steps,
factorizations, path time, solver time, other time, other / solver, ms a factorization of
each, and with ``--profile`` the other work's largest entries (cProfile, one more run).
Run: .venv/bin/python benchmarks/bench_step_work.py [--rounds 3] [--profile]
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

from bench_schemes import specimen, warm_up  # noqa: E402

from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402


def timed_run(case, lattice, settings) -> dict:
    """One IMPL-EX run with its solver's calls timed (a wrapper on this run's solver)."""
    problem = path_problem(case, lattice)
    solver = problem.system.solver
    inner = solver.solve
    spent = [0.0]

    def solve(b, x):
        t = time.perf_counter()
        try:
            return inner(b, x)
        finally:
            spent[0] += time.perf_counter() - t

    solver.solve = solve
    t0 = time.perf_counter()
    res = follow_path(problem, settings, implex.Settings())
    wall = time.perf_counter() - t0
    problem.destroy()
    other = wall - spent[0]
    n = res.factorizations
    return {"steps": len(res.records), "factorizations": n, "wall": wall,
            "solver": spent[0], "other": other, "ratio": other / spent[0],
            "solver_ms": 1e3 * spent[0] / n, "other_ms": 1e3 * other / n,
            "complete": res.complete, "stop": res.stop_reason}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    case, lattice, base = specimen()
    settings = replace(base, stop_post_peak=0.2)
    warm_up(lattice, case, base)
    print("| run | steps | factorizations | path (s) | solver (s) | other (s) | other / solver "
          "| solver ms a factorization | other ms a factorization | complete |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for k in range(a.rounds):
        r = timed_run(case, lattice, settings)
        print(f"| {k + 1} | {r['steps']} | {r['factorizations']} | {r['wall']:.2f} | "
              f"{r['solver']:.2f} | {r['other']:.2f} | {r['ratio']:.2f} | "
              f"{r['solver_ms']:.2f} | {r['other_ms']:.2f} | {r['complete']} |")
    if a.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
        timed_run(case, lattice, settings)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
