"""The factorization of IMPL-EX's own matrices, by package and ordering (issue 33, item 2:
what one factorization costs before how many are made), and how much of each matrix its
successor keeps (item 3: what a factorization kept over steps could reuse).

IMPL-EX to 20 % post-peak (``--stop-post-peak``) on the speed benchmark's specimen
(bench_schemes.py: the paper circles specimen, seed 1, frictionless platens; its sides x
``--scale``) keeps every 25th matrix it factors and says how far each is from symmetric
(||A - A^T||_inf / ||A||_inf: a Cholesky needs 0); then each factor package and ordering
present factors those matrices in turn, the first one's symbolic factorization kept as a run
keeps it, two solves each (a step's), in ``--rounds`` rounds (packages alternating), the
median and least ms a matrix. MUMPS's orderings are asked for by ICNTL(7) (its own: 7, the
automatic choice; a build without METIS, SCOTCH or PORD falls back to another).

``--changed``: the share of the unknowns whose row or column of the matrix changes from one
factored matrix to the next (an entry by more than ``tol`` x the largest of its row, at
tol 1e-12, 1e-3 and 0.1), before the peak and after it: the unknowns a factorization of an
earlier matrix, or a Schur complement of an unchanged part, would have to take anew.
``--krylov``: Krylov methods with algebraic multigrid or incomplete factorizations on four
of the kept matrices, each solved once to a relative residual of 1e-9 (at most 500
iterations), against a factorization's time.

PETSc's own count of the run's factorizations (symbolic and numeric) and of their flops:
``--rounds 0`` (the run alone) with ``PETSC_OPTIONS="-log_view :FILE"``.
Run: .venv/bin/python benchmarks/bench_factor_orderings.py [--rounds 5] [--every 25]
[--scale 4 --stop-post-peak 0.9] [--changed] [--krylov] [--only mumps]
[--mumps icntl_8=0 cntl_1=0 ...]   (each --mumps item: one more MUMPS row with those controls)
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
from bench_schemes import specimen  # noqa: E402

from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex, linear  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402

# (package, ordering): PETSc's LU takes a PETSc ordering, MUMPS an ICNTL(7) value
MUMPS_ORDERINGS = {"amd": 0, "amf": 2, "scotch": 3, "pord": 4, "metis": 5, "qamd": 6}
CONFIGS = (("petsc", "amd"), ("petsc", "qmd"), ("petsc", "nd"), ("petsc", "rcm"),
           ("umfpack", None), ("klu", None), ("mumps", None),
           *(("mumps", o) for o in MUMPS_ORDERINGS), ("superlu", None))
CHANGE_TOLERANCES = (1e-12, 1e-3, 0.1)
# Krylov solves to a relative residual of 1e-9 (right-preconditioned: the true residual), at
# most 500 iterations (restart 100): ``--krylov``
KRYLOV = {"GMRES + BoomerAMG": {"pc_type": "hypre", "pc_hypre_type": "boomeramg"},
          "GMRES + GAMG": {"pc_type": "gamg"},
          "GMRES + ILU(0)": {"pc_type": "ilu"},
          "GMRES + ILU(2)": {"pc_type": "ilu", "pc_factor_levels": "2"},
          "BiCGStab + ILU(1)": {"ksp_type": "bcgs", "pc_type": "ilu", "pc_factor_levels": "1"}}


def changed_shares(new: np.ndarray, old: np.ndarray, indptr: np.ndarray,
                   indices: np.ndarray, tolerances=CHANGE_TOLERANCES) -> list[float]:
    """At each tolerance, the share of unknowns whose row or column holds an entry that
    moved by more than it x the largest entry of its row in ``old`` (both CSR values on one
    pattern)."""
    n = len(indptr) - 1
    rows = np.repeat(np.arange(n), np.diff(indptr))
    row_max = np.zeros(n)
    np.maximum.at(row_max, rows, np.abs(old))
    change, scale = np.abs(new - old), row_max[rows]
    shares = []
    for tol in tolerances:
        moved = change > tol * scale
        touched = np.zeros(n, dtype=bool)
        touched[rows[moved]] = True
        touched[indices[moved]] = True
        shares.append(float(touched.mean()))
    return shares


def matrices(every: int, scale: float, stop: float, changed: bool) -> tuple[list, dict]:
    """Every ``every``-th matrix the run factors (copies), the run's figures and, with
    ``changed``, each factored matrix's changed share against the one before it."""
    kept, seen, shares, at_record = [], [0], [], []
    last = {}
    solve = linear.LinearSolver.solve

    def keeping(self, b, x):
        state = self.A.stateGet()
        if getattr(self, "_kept_state", None) != state:
            self._kept_state = state
            seen[0] += 1
            if seen[0] % every == 0:
                kept.append(self.A.duplicate(copy=True))
            if changed:
                indptr, indices, values = self.A.getValuesCSR()
                if "values" in last:
                    shares.append(changed_shares(values, last["values"], indptr, indices))
                last["values"] = values.copy()
        return solve(self, b, x)

    linear.LinearSolver.solve = keeping
    try:
        case, lattice, base = specimen(scale=scale)
        problem = path_problem(case, lattice)
        res = follow_path(problem, replace(base, stop_post_peak=stop), implex.Settings(),
                          on_step=lambda *_: at_record.append(seen[0]))
        problem.destroy()
    finally:
        linear.LinearSolver.solve = solve
    force = np.array([r.force for r in res.records])
    peak = int(np.argmax(force))
    figures = {"steps": len(res.records), "factorizations": res.factorizations,
               "peak_MPa": float(force[peak]) / lattice.width, "complete": res.complete,
               # shares[k] compares matrix k + 2 with k + 1 (1-based): split at the peak
               "shares": np.array(shares).reshape(-1, len(CHANGE_TOLERANCES)),
               "peak_matrix": at_record[peak]}
    return kept, figures


def print_changed(fig: dict) -> None:
    shares, split = fig["shares"], fig["peak_matrix"] - 1
    print("| matrices | count | " + " | ".join(
        f"changed at {t:g}: median (90th percentile)" for t in CHANGE_TOLERANCES) + " |")
    print("|---|---|" + "---|" * len(CHANGE_TOLERANCES))
    for name, part in (("to the peak", shares[:split]), ("after it", shares[split:])):
        if len(part):
            print(f"| {name} | {len(part)} | " + " | ".join(
                f"{np.median(c):.3f} ({np.percentile(c, 90):.3f})" for c in part.T) + " |")


def asymmetry(A) -> float:
    from petsc4py import PETSc

    T = A.duplicate(copy=True)
    T.transpose()
    T.axpy(-1.0, A)
    out = T.norm(PETSc.NormType.INFINITY) / A.norm(PETSc.NormType.INFINITY)
    T.destroy()
    return float(out)


def mumps_variant(text: str) -> dict:
    """``icntl_8=0,cntl_1=0``: MUMPS's controls as PETSc options (mat_mumps_icntl_8 0, ...)."""
    out = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep or not key.startswith(("icntl_", "cntl_")) or not value:
            raise ValueError(f"--mumps {text!r}: each item icntl_N=V or cntl_N=V")
        out["mat_mumps_" + key] = value
    return out


def one_round(mats: list, package: str, ordering: str | None,
              extra: dict | None = None) -> tuple[float, float]:
    """ms a matrix: its numeric factorization and two solves, after the first's set-up; and
    the largest relative residual ||A x - b|| / ||b|| of the solves (``extra``: more
    options of the package, e.g. MUMPS's controls, that may cost accuracy)."""
    from petsc4py import PETSc

    ksp = PETSc.KSP().create()
    tag = "".join(ch if ch.isalnum() else "_" for ch in str(sorted((extra or {}).items())))
    prefix = f"bench_{package}_{ordering or 'own'}_{tag}_"
    ksp.setOptionsPrefix(prefix)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType(package)
    db = PETSc.Options()
    options = dict(extra or {})
    if ordering and package == "mumps":
        options["mat_mumps_icntl_7"] = MUMPS_ORDERINGS[ordering]
    elif ordering:
        pc.setFactorOrdering(ordering)
    for key, value in options.items():
        db[prefix + key] = value
    if options:
        ksp.setFromOptions()
    A = mats[0].duplicate(copy=True)
    ksp.setOperators(A)
    b, x, r = A.createVecLeft(), A.createVecRight(), A.createVecLeft()
    b.set(1.0)
    ksp.solve(b, x)                    # the symbolic factorization, once
    worst, spent = 0.0, 0.0
    for m in mats[1:]:
        t = time.perf_counter()
        m.copy(A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        ksp.solve(b, x)
        ksp.solve(b, x)
        spent += time.perf_counter() - t
        A.mult(x, r)                   # (untimed) the solve's residual
        r.axpy(-1.0, b)
        worst = max(worst, r.norm() / b.norm())
    for key in options:
        db.delValue(prefix + key)
    ksp.destroy()
    A.destroy()
    return 1e3 * spent / (len(mats) - 1), worst


def krylov_solve(A, options: dict) -> tuple[float, int, bool]:
    """One solve of A x = 1 from zero by a Krylov method with its preconditioner set up for
    A: (ms, iterations, converged to the relative residual 1e-9)."""
    from petsc4py import PETSc

    db = PETSc.Options()
    prefix = "bench_krylov_"
    settings = {"ksp_type": "gmres", "ksp_rtol": "1e-9", "ksp_atol": "0",
                "ksp_max_it": "500", "ksp_gmres_restart": "100", "ksp_pc_side": "right",
                "ksp_norm_type": "unpreconditioned", **options}
    for key, value in settings.items():
        db[prefix + key] = value
    ksp = PETSc.KSP().create()
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setFromOptions()
    b, x = A.createVecLeft(), A.createVecRight()
    b.set(1.0)
    t = time.perf_counter()
    ksp.solve(b, x)
    ms = 1e3 * (time.perf_counter() - t)
    out = (ms, ksp.getIterationNumber(), ksp.getConvergedReason() > 0)
    ksp.destroy()
    for key in settings:
        db.delValue(prefix + key)
    return out


def print_krylov(mats: list) -> None:
    """Each Krylov method on four of the kept matrices (the first, the last and two between)."""
    picks = sorted({0, len(mats) // 3, 2 * len(mats) // 3, len(mats) - 1})
    print(f"Krylov solves on kept matrices {', '.join(str(k + 1) for k in picks)} of "
          f"{len(mats)}:")
    print("| method | ms a solve (median) | iterations (median) | converged |")
    print("|---|---|---|---|")
    for name, options in KRYLOV.items():
        runs = [krylov_solve(mats[k], options) for k in picks]
        print(f"| {name} | {np.median([r[0] for r in runs]):.1f} | "
              f"{np.median([r[1] for r in runs]):.0f} | {sum(r[2] for r in runs)} of "
              f"{len(runs)} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--every", type=int, default=25)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--stop-post-peak", type=float, default=0.2)
    ap.add_argument("--changed", action="store_true")
    ap.add_argument("--krylov", action="store_true")
    ap.add_argument("--mumps", nargs="*", default=[], metavar="ICNTL_N=V,...",
                    help="more MUMPS rows, each with these controls (e.g. icntl_8=0 for no "
                         "scaling, cntl_1=0 for no threshold pivoting)")
    ap.add_argument("--only", choices=("mumps",),
                    help="only MUMPS in its own ordering, and the --mumps rows")
    args = ap.parse_args()
    try:
        variants = [(text, mumps_variant(text)) for text in args.mumps]
    except ValueError as err:
        ap.error(str(err))
    if args.every < 1 or args.rounds < 0:
        ap.error("--every must be >= 1 and --rounds >= 0")
    if not (args.scale > 0 and 0 < args.stop_post_peak < 1):
        ap.error("--scale must be > 0 and --stop-post-peak in (0, 1)")
    mats, fig = matrices(args.every, args.scale, args.stop_post_peak, args.changed)
    asym = np.array([asymmetry(m) for m in mats])
    print(f"IMPL-EX to {args.stop_post_peak:.0%} post-peak at {args.scale:g} x the sides: "
          f"{fig['steps']} steps, {fig['factorizations']} factorizations, peak "
          f"{fig['peak_MPa']:.3f} MPa, complete {fig['complete']}; {len(mats)} matrices kept "
          f"({mats[0].getSize()[0]} unknowns, "
          f"{int(mats[0].getInfo()['nz_used'])} nonzeros); ||A - A^T|| / ||A||: "
          f"{int((asym < 1e-12).sum())} within 1e-12, median {np.median(asym):.3f}, "
          f"max {asym.max():.3f}")
    if args.changed:
        print_changed(fig)
    if args.krylov:
        print_krylov(mats)
    if args.rounds < 1:
        return
    present = {"petsc", "klu", "superlu", *linear.factor_packages()}
    from petsc4py import PETSc

    configs = [(*c, "") for c in CONFIGS if c[0] in present
               and (c[0] != "klu" or PETSc.Sys.hasExternalPackage("suitesparse"))
               and (args.only is None or (c[0] == args.only and c[1] is None))]
    if "mumps" in present:
        configs += [("mumps", None, text) for text, _ in variants]
    extras = dict(variants)
    times: dict = {c: [] for c in configs}
    worst: dict = {c: 0.0 for c in configs}
    for _ in range(args.rounds):
        for c in configs:
            try:
                ms, res = one_round(mats, c[0], c[1], extras.get(c[2]))
                times[c].append(ms)
                worst[c] = max(worst[c], res)
            except PETSc.Error as exc:
                times[c].append(float("nan"))
                print(f"{c}: PETSc error {exc.ierr}")
    print("| package | ordering | controls | ms a matrix: factor + 2 solves (median) | least "
          "| largest relative residual |")
    print("|---|---|---|---|---|---|")
    for (package, ordering, text), t in times.items():
        print(f"| {package} | {ordering or 'its own'} | {text or '-'} | {np.median(t):.2f} | "
              f"{min(t):.2f} | {worst[(package, ordering, text)]:.1e} |")


if __name__ == "__main__":
    main()
