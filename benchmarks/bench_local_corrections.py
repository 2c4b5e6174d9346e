"""Corrections on the few unknowns that hold a step's out-of-balance (issue 33, item 2: a
rule tried against IMPL-EX's factorizations a step, left off; docs/solvers.md, "Corrections
on the unknowns that hold the out-of-balance").

Where a step's out-of-balance sits (``--where``): IMPL-EX at its defaults to 20 % post-peak
on a paper family's specimen (seed 1, frictionless platens, lateral control); at each call
of its corrections, the number of free unknowns that hold 50 and 90 % of the squared
residual (weighed as the out-of-balance is), and what one Newton iteration on those 90 %
alone (the block of the iterate's matrix, the other unknowns held and those of the control
too), and on them with one ring of their neighbours, leaves, against the corrections' first
iterate (a factorization of the whole matrix).
The run's own corrections go on as at the defaults, so its path is the default one.

The rule (``--variants 6,10 --share 0.9``): before the corrections, up to N iterations each on
the unknowns holding ``share`` of the squared residual at that iterate, on the block of the
start's matrix (one assembly, no factorization of the whole); the best iterate is kept if
within the target, else the corrections start from it. The six families to 20 % post-peak
(or the 5 % lateral stop), each variant after the defaults, one process; one JSON line a
run, then each variant's sums. A prototype: it wraps ``implex.correct`` in this process, and
the block is factored by scipy's SuperLU.
Run: .venv/bin/python benchmarks/bench_local_corrections.py --where [--family circles]
     .venv/bin/python benchmarks/bench_local_corrections.py --variants 6,10 [--share 0.9]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spl  # noqa: E402
from bench_corrections_matrix import FAMILIES, add_to, json_row, print_sums  # noqa: E402
from bench_schemes import run, specimen  # noqa: E402

from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex, implex_law  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.static import respond  # noqa: E402

DEFAULT_CORRECT = implex.correct
BANDS = ((0.003, 0.01), (0.01, 0.03), (0.03, np.inf))


def iterate_matrix(system, trial, ix, chord) -> sp.csr_matrix:
    """The free-free matrix of the corrections at ``trial``'s iterate (assembled into the
    system's matrix, as the corrections' first iteration does), as scipy CSR."""
    asm = system.assembler
    law = trial.res if trial.res.tangent is not None else implex_law.law_at(system, trial.q)[1]
    _, S = implex_law.linear_law(system, None, ix.min_stiffness, chord, response=law)
    asm.tangent(S)
    n = len(asm.free)
    return sp.csr_matrix((asm._values.copy(), asm._indices, asm._indptr), shape=(n, n))


def holding(r: np.ndarray, share: float) -> np.ndarray:
    """The fewest unknowns holding ``share`` of sum(r^2), largest first."""
    e = r ** 2
    order = np.argsort(e)[::-1]
    return order[:np.searchsorted(np.cumsum(e[order]) / e.sum(), share) + 1]


def local_iteration(system, K, q, lam, f, c, share, scale, floor, weight, rings=0):
    """One Newton iteration on the unknowns holding ``share`` of the squared (weighed)
    residual and ``rings`` rings of their neighbours in K, the control's unknowns held:
    (q, f, response, out-of-balance)."""
    free = system.assembler.free
    fh = system.model.load_direction[free]
    r = f[free] - lam * fh
    held = np.zeros(len(free), dtype=bool)
    held[holding(r if weight is None else r * weight, share)] = True
    for _ in range(rings):
        held = (abs(K) @ held.astype(float)) > 0
    block = np.flatnonzero(held & (np.abs(np.asarray(c)) == 0))
    q = q.copy()
    q[free[block]] += spl.spsolve(K[block][:, block].tocsc(), -r[block])
    f, res = respond(system, q, "none")
    return q, f, res, implex_law.out_of_balance(f[free] - lam * fh, lam, scale, floor, weight)


def where(family: str) -> None:
    case, lattice, base = specimen(family)
    rows = []

    def correct(system, trial, c, ix, scale, floor, chord=None, weight=None):
        free = system.assembler.free
        r = trial.f_int[free] - trial.lam * system.model.load_direction[free]
        r = r if weight is None else r * weight
        K = iterate_matrix(system, trial, ix, chord)
        local = [local_iteration(system, K, trial.q, trial.lam, trial.f_int, c, 0.9, scale,
                                 floor, weight, rings)[3] for rings in (0, 1)]
        first = DEFAULT_CORRECT(system, trial, c, replace(ix, corrections=1), scale, floor,
                                chord, weight)
        rows.append((trial.err, len(holding(r, 0.5)), len(holding(r, 0.9)), *local,
                     first.err))
        return DEFAULT_CORRECT(system, trial, c, ix, scale, floor, chord, weight)

    implex.correct = correct
    problem = path_problem(case, lattice)
    res = follow_path(problem, replace(base, stop_post_peak=0.2), implex.Settings())
    implex.correct = DEFAULT_CORRECT
    n = len(problem.system.assembler.free)
    problem.destroy()
    L = np.array(rows)
    target = implex.Settings().target       # the corrections' aim, the scheme's default
    print(f"{family}: {len(res.records)} steps, {res.factorizations} factorizations, "
          f"{len(L)} calls of the corrections, {n} free unknowns")
    print("| out-of-balance at the start | calls | unknowns holding 50 % of r^2 (median) | "
          "90 % | one iteration on the 90 %: out-of-balance / start (median), within the "
          "target | the same with one ring of neighbours | the corrections' first iterate: "
          "the same |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi in BANDS:
        m = (L[:, 0] >= lo) & (L[:, 0] < hi)
        if m.any():
            band = f"{lo:.1%}–{hi:.0%}" if np.isfinite(hi) else f"over {lo:.0%}"
            print(f"| {band} | {m.sum()} | {np.median(L[m, 1]):.0f} | "
                  f"{np.median(L[m, 2]):.0f} | " + " | ".join(
                      f"{np.median(L[m, k] / L[m, 0]):.2f}, {(L[m, k] <= target).mean():.0%}"
                      for k in (3, 4, 5)) + " |")


def local_first(iterations: int, share: float, counter: list):
    """implex.correct with up to ``iterations`` local ones first."""
    def correct(system, trial, c, ix, scale, floor, chord=None, weight=None):
        if trial.err <= ix.target:
            return DEFAULT_CORRECT(system, trial, c, ix, scale, floor, chord, weight)
        K = iterate_matrix(system, trial, ix, chord)
        q, f, best = trial.q, trial.f_int, trial
        for _ in range(iterations):
            q, f, res, err = local_iteration(system, K, q, trial.lam, f, c, share, scale,
                                             floor, weight)
            counter[0] += 1
            if err < best.err:
                best = implex_law.Trial(q, trial.lam, f, res, err, factorizations=0)
            if err <= ix.target:
                return best
        return DEFAULT_CORRECT(system, best, c, ix, scale, floor, chord, weight)
    return correct


def variants(names: list[int], share: float) -> None:
    sums: dict = {}
    for family in FAMILIES:
        case, lattice, base = specimen(family)
        settings = replace(base, stop_post_peak=0.2, max_lateral_strain=0.05)
        for k in [0, *names]:
            counter = [0]
            implex.correct = local_first(k, share, counter) if k else DEFAULT_CORRECT
            try:
                r = run(lattice, case, settings, implex.Settings())
            finally:
                implex.correct = DEFAULT_CORRECT
            name = f"local {k}" if k else "defaults"
            add_to(sums, name, r)
            print(json.dumps({**json_row(family, 1.0, name, r), "share": share,
                              "local_iterations": counter[0],
                              "reached_20": r["reached_20pct_post_peak"]}), flush=True)
    print_sums(sums)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--where", action="store_true")
    ap.add_argument("--family", default="circles", choices=FAMILIES)
    ap.add_argument("--variants", default="6,10")
    ap.add_argument("--share", type=float, default=0.9)
    args = ap.parse_args()
    try:
        counts = [int(k) for k in args.variants.split(",")]
    except ValueError:
        counts = [0]
    if min(counts) < 1 or not 0 < args.share <= 1:
        ap.error("--variants must be integers >= 1 (iterations), --share in (0, 1]")
    if args.where:
        where(args.family)
    else:
        variants(counts, args.share)


if __name__ == "__main__":
    main()
