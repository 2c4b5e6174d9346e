"""Facet-law throughput: 10^6 point evaluations with the consistent tangent (numpy's
facet_response); then one evaluation of the paper circles specimen's points (seed 1, 3184
points, a loaded state: the elastic solve at 90 % of the first facet's strength, its
strains x 3), numpy (model.evaluate_reference) against compiled (model.evaluate), best
of 200.

Run: .venv/bin/python benchmarks/bench_facet_law.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from facet_helpers import random_states  # noqa: E402

from ldpm_implicit.mechanics.facet_law import facet_response  # noqa: E402
from ldpm_implicit.mechanics.params import FacetParams  # noqa: E402


def main(n: int = 10**6, repeats: int = 5) -> None:
    p = FacetParams()
    c, state, (eN, eT, eV), _ = random_states(p, n, steps=2)
    E = (eN * 1.1, eT * 1.1, eV * 1.1)
    for tangent in ("none", "secant", "consistent"):
        best = min(_time(p, c, E, state, tangent) for _ in range(repeats))
        print(f"| {n:,} points, tangent = {tangent} | {best:.3f} s |")


def paper_specimen(repeats: int = 200) -> None:
    import numpy as np

    from ldpm_implicit.config import Case
    from ldpm_implicit.geometry import generate_mesostructure
    from ldpm_implicit.mechanics.model import evaluate, evaluate_reference
    from ldpm_implicit.pipeline import path_problem
    from ldpm_implicit.solvers.path import first_event
    from ldpm_implicit.solvers.static import respond, solve_free
    from ldpm_implicit.tessellation import tessellate

    case = Case.load(ROOT / "cases" / "paper_circles.toml",
                     {"loading.kind": "compression", "loading.platens": "frictionless"})
    lattice = tessellate(case, generate_mesostructure(case)[0])
    problem = path_problem(case, lattice)
    system = problem.system
    model, pts = system.model, system.points
    free = system.assembler.free
    fh = model.load_direction[free]
    respond(system, np.zeros(model.n_dofs))          # the elastic tangent
    unit = solve_free(system, fh)
    unit /= float(fh @ unit)                          # a unit platen displacement
    q = np.zeros(model.n_dofs)
    q[free] = 0.9 * first_event(system, unit, free, model.n_dofs) * unit
    eps = tuple(3.0 * e for e in system.assembler.strains(q))
    print(f"| paper specimen, {len(pts)} points, tension at "
          f"{np.mean(eps[0] > 0):.0%} of them | numpy (ms) | compiled (ms) | ratio |")
    print("|---|---|---|---|")
    for tangent in ("none", "consistent", "compression"):
        times = []
        for law in (evaluate_reference, evaluate):
            law(model, eps, system.state, pts, tangent)
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                law(model, eps, system.state, pts, tangent)
                best = min(best, time.perf_counter() - t0)
            times.append(best)
        print(f"| tangent = {tangent} | {1e3 * times[0]:.3f} | {1e3 * times[1]:.3f} | "
              f"{times[0] / times[1]:.1f} |")
    problem.destroy()


def _time(p, c, E, state, tangent):
    t0 = time.perf_counter()
    facet_response(p, c, *E, state, tangent=tangent)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
    paper_specimen()
