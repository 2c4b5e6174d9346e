"""The factorization of IMPL-EX's own matrices, by package and ordering (issue 33, item 2:
what one factorization costs before how many are made).

IMPL-EX to 20 % post-peak on the speed benchmark's specimen (bench_schemes.py: the paper
circles specimen, seed 1, frictionless platens) keeps every 25th matrix it factors and says
how far each is from symmetric (||A - A^T||_inf / ||A||_inf: a Cholesky needs 0); then each
factor package and ordering present factors those matrices in turn, the first one's symbolic
factorization kept as a run keeps it, two solves each (a step's), in ``--rounds`` rounds
(packages alternating), the median and least ms a matrix. PETSc's own count of the run's
factorizations (symbolic and numeric) and of their flops: ``--rounds 0`` (the run alone)
with ``PETSC_OPTIONS="-log_view :FILE"``.
Run: .venv/bin/python benchmarks/bench_factor_orderings.py [--rounds 5] [--every 25]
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

import numpy as np  # noqa: E402
from bench_schemes import run, specimen  # noqa: E402

from ldpm_implicit.solvers import implex, linear  # noqa: E402

CONFIGS = (("petsc", "amd"), ("petsc", "qmd"), ("petsc", "nd"), ("petsc", "rcm"),
           ("umfpack", None), ("klu", None), ("mumps", None), ("superlu", None))


def matrices(every: int) -> tuple[list, dict]:
    """Every ``every``-th matrix the run factors (copies) and the run's figures."""
    kept, seen = [], [0]
    solve = linear.LinearSolver.solve

    def keeping(self, b, x):
        state = self.A.stateGet()
        if getattr(self, "_kept_state", None) != state:
            self._kept_state = state
            seen[0] += 1
            if seen[0] % every == 0:
                kept.append(self.A.duplicate(copy=True))
        return solve(self, b, x)

    linear.LinearSolver.solve = keeping
    try:
        case, lattice, base = specimen()
        figures = run(lattice, case, replace(base, stop_post_peak=0.2), implex.Settings())
    finally:
        linear.LinearSolver.solve = solve
    return kept, figures


def asymmetry(A) -> float:
    from petsc4py import PETSc

    T = A.duplicate(copy=True)
    T.transpose()
    T.axpy(-1.0, A)
    out = T.norm(PETSc.NormType.INFINITY) / A.norm(PETSc.NormType.INFINITY)
    T.destroy()
    return float(out)


def one_round(mats: list, package: str, ordering: str | None) -> float:
    """ms a matrix: its numeric factorization and two solves, after the first's set-up."""
    from petsc4py import PETSc

    ksp = PETSc.KSP().create()
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType(package)
    if ordering:
        pc.setFactorOrdering(ordering)
    A = mats[0].duplicate(copy=True)
    ksp.setOperators(A)
    b, x = A.createVecLeft(), A.createVecRight()
    b.set(1.0)
    ksp.solve(b, x)                    # the symbolic factorization, once
    t = time.perf_counter()
    for m in mats[1:]:
        m.copy(A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        ksp.solve(b, x)
        ksp.solve(b, x)
    ms = 1e3 * (time.perf_counter() - t) / (len(mats) - 1)
    ksp.destroy()
    A.destroy()
    return ms


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--every", type=int, default=25)
    args = ap.parse_args()
    mats, fig = matrices(args.every)
    asym = np.array([asymmetry(m) for m in mats])
    print(f"IMPL-EX to 20 % post-peak: {fig['steps']} steps, {fig['factorizations']} "
          f"factorizations; {len(mats)} matrices kept ({mats[0].getSize()[0]} unknowns, "
          f"{int(mats[0].getInfo()['nz_used'])} nonzeros); ||A - A^T|| / ||A||: "
          f"{int((asym < 1e-12).sum())} within 1e-12, median {np.median(asym):.3f}, "
          f"max {asym.max():.3f}")
    if args.rounds < 1:
        return
    present = {"petsc", "klu", "superlu", *linear.factor_packages()}
    from petsc4py import PETSc

    configs = [c for c in CONFIGS if c[0] in present
               and (c[0] != "klu" or PETSc.Sys.hasExternalPackage("suitesparse"))]
    times: dict = {c: [] for c in configs}
    for _ in range(args.rounds):
        for c in configs:
            try:
                times[c].append(one_round(mats, *c))
            except PETSc.Error as exc:
                times[c].append(float("nan"))
                print(f"{c}: PETSc error {exc.ierr}")
    print("| package | ordering | ms a matrix: factor + 2 solves (median) | least |")
    print("|---|---|---|---|")
    for (package, ordering), t in times.items():
        print(f"| {package} | {ordering or 'its own'} | {np.median(t):.2f} | {min(t):.2f} |")


if __name__ == "__main__":
    main()
