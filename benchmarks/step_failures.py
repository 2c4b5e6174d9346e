"""Why IMPL-EX steps fail past the peak: on a paper specimen run with
cases/paper_compression.toml's overrides to 20 % post-peak, every linear solve past the peak
whose full-law out-of-balance is over the tolerance is classified by its worst-predicted
point, the one whose stress the step's linear law misses by the largest force (the stress
miss x the point's length): where that point was and went (C: compression, T: tension) and
which stress it missed (N or T). "opens, loses its shear" marks a C -> T point whose shear
fell below 0.2 x its committed one: a cracked facet that carried friction's shear (up to
sigma_s at sigma_N = 0, eq 42) and opens onto its damaged tensile boundary
(docs/theory.md, "Friction's shear at an opening crack").

Prints a Markdown table of the classes (count, share); how often the largest residual entry
is a cell's moment, and how many of the failed solves the "forces" measure of
[solver] implex_balance would have within the tolerance (docs/solvers.md, "The
out-of-balance of the rotations"); for the opening class, the median committed shear and
opening strain. Instruments the solve (it wraps
implex_law.linear_step); the run itself is the one `ldpm run` makes.
Run: .venv/bin/python benchmarks/step_failures.py [family seed]   (default: ellipses_2 12)
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import ldpm_implicit.solvers.implex as implex  # noqa: E402
from ldpm_implicit import pipeline  # noqa: E402
from ldpm_implicit.config import read_case  # noqa: E402
from ldpm_implicit.mechanics.model import (  # noqa: E402
    force_weights,
)
from ldpm_implicit.solvers.implex_law import linear_law  # noqa: E402
from ldpm_implicit.solvers.stepping import run_steps  # noqa: E402
from ldpm_implicit.tomltable import tomllib  # noqa: E402


def scheme_for(family: str, seed: int):
    """The ImplexScheme of a paper specimen with the study's overrides, and its settings and
    lattice."""
    data = tomllib.loads((ROOT / "cases" / "paper_compression.toml").read_text())
    case = read_case(ROOT / "cases" / f"paper_{family}.toml",
                     {**data["overrides"], "seed": seed})
    lattice = pipeline.tessellate(case, pipeline.mesostructure(case, None)[0])
    settings = case.solver.path
    scheme = implex.ImplexScheme(pipeline.path_problem(case, lattice), settings,
                                 case.solver.scheme_settings())
    return scheme, settings, lattice


def moments(scheme, out, w) -> tuple[bool, float]:
    """Whether a solve's largest residual entry is a cell's moment, and its out-of-balance with
    the moments over the cells' radii of gyration (implex_balance = "forces": ``w``, the free
    DOFs' factors) as a fraction of its own (the default measure's)."""
    free = scheme.system.assembler.free
    r = np.abs(out.f_int[free] - out.lam * scheme.fh)
    return bool(free[np.argmax(r)] % 3 == 2), float(np.max(r * w) / np.max(r))


def classify(scheme, lattice, eps_star, out, chord, min_stiffness) -> tuple[str, tuple]:
    """The class of a failed solve by its worst-predicted point, and (its committed shear,
    its opening strain) where it opened and lost its shear."""
    system = scheme.system
    s0, S = linear_law(system, eps_star, min_stiffness, chord)
    e_new = np.array(system.assembler.strains(out.q))
    predicted = s0 + np.einsum("pij,jp->pi", S, e_new - np.array(scheme.eps_n))
    old, new = system.state, out.res.state
    full = np.stack([new.sigma_N, new.sigma_T], axis=-1)
    miss = np.abs(predicted - full) * lattice.point_length[system.points][:, None]
    p = int(np.argmax(miss.max(axis=1)))
    went = f"{'C' if old.eps_N[p] <= 0 else 'T'} -> {'C' if new.eps_N[p] <= 0 else 'T'}"
    which = "N" if miss[p, 0] >= miss[p, 1] else "T"
    if (went == "C -> T" and which == "T"
            and abs(new.sigma_T[p]) < 0.2 * abs(old.sigma_T[p])):
        return "C -> T, opens, loses its shear", (abs(old.sigma_T[p]), new.eps_N[p])
    return f"{went}, {which}", ()


def main(family: str = "ellipses_2", seed: int = 12) -> None:
    scheme, settings, lattice = scheme_for(family, seed)
    tol = scheme.ix.tolerance
    plain = implex.linear_step
    classes: Counter = Counter()
    opening = []
    largest = []          # (largest entry a moment, the out-of-balance in "forces")
    solves = [0]
    to_forces = force_weights(scheme.system.model)[scheme.system.assembler.free]

    def instrumented(system, q, lam, eps_star, tau, c, scale, floor, carry=None,
                     min_stiffness=0.0, chord=None, weight=None):
        out = plain(system, q, lam, eps_star, tau, c, scale, floor, carry, min_stiffness,
                    chord, weight)
        if scheme.passed_peak:
            solves[0] += 1
            if np.isfinite(out.err) and out.err > tol:
                name, detail = classify(scheme, lattice, eps_star, out, chord, min_stiffness)
                classes[name] += 1
                rotation, share = moments(scheme, out, to_forces)
                largest.append((rotation, share * out.err))
                if detail:
                    opening.append(detail)
        return out

    implex.linear_step = instrumented
    try:
        res = run_steps(scheme, settings, lattice.height, lattice.width)
    finally:
        implex.linear_step = plain
        scheme.system.destroy()
    failed = sum(classes.values())
    print(f"{family} seed {seed}: {scheme.step} steps, {res.factorizations} factorizations, "
          f"{res.stop_reason}; past the peak {solves[0]} linear solves, {failed} over the "
          f"tolerance ({tol:.0%})\n")
    print("| worst-predicted point (was -> went, stress missed) | solves | share |")
    print("|---|---|---|")
    for name, n in classes.most_common():
        print(f"| {name} | {n} | {n / failed:.0%} |")
    rotation, forces = np.array(largest).T
    print(f"\nthe largest residual entry a cell's moment: {rotation.mean():.0%} of the failed "
          f"solves; with the moments over the cells' radii of gyration (implex_balance = "
          f"\"forces\") {np.mean(forces <= tol):.0%} of them within the tolerance (their "
          f"out-of-balance: median {np.median(forces):.2%})")
    if opening:
        shear, strain = np.array(opening).T
        p = scheme.system.model.params
        print(f"\nopening and losing its shear: committed |sigma_T| median "
              f"{np.median(shear):.2f} MPa (10-90 %: {np.percentile(shear, 10):.2f}-"
              f"{np.percentile(shear, 90):.2f}; sigma_s = {p.sigma_s:.2f}), opening eps_N "
              f"median {np.median(strain):.1e} (sigma_t / E0 = {p.sigma_t / p.E0:.1e})")


if __name__ == "__main__":
    main(*(sys.argv[1], int(sys.argv[2])) if len(sys.argv) > 2 else ())
