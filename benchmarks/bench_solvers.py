"""Cost of the path following per control method, on a paper specimen in uniaxial tension
(150 x 300 mm circles, bonded platens) to 20 % post-peak.

Reports steps, Newton iterations, factorizations, wall time, and the ratio of the wall time to
(iterations x the cost of one iteration's work: one facet-law pass with assembly, one
factorization and two solves) -- the overhead of the driver (target <= 2).
Run: .venv/bin/python benchmarks/bench_solvers.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.config import read_case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.mechanics.loading import Loading  # noqa: E402
from ldpm_implicit.mechanics.model import build_model, force_controlled  # noqa: E402
from ldpm_implicit.scenes.uniaxial import lateral_gauge  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.path import PathSettings  # noqa: E402
from ldpm_implicit.solvers.problem import make_problem  # noqa: E402
from ldpm_implicit.solvers.static import make_system, respond, solve_free  # noqa: E402
from ldpm_implicit.tessellation import tessellate  # noqa: E402


def iteration_cost(system, q) -> float:
    asm = system.assembler
    rhs = np.ones(asm.n_free)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        respond(system, q)            # law + force + tangent (a new matrix: refactorization)
        solve_free(system, rhs)
        solve_free(system, rhs)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    case = read_case(ROOT / "cases" / "paper_circles.toml")
    meso, _ = generate_mesostructure(case)
    lattice = tessellate(case, meso)
    print("| control | stop | steps | iterations | factorizations | wall (s) | "
          "wall / (iterations x iteration cost) |")
    print("|---|---|---|---|---|---|---|")
    for control in ("displacement", "arc_length", "indirect", "dissipation",
                    "dissipation_secant"):
        model = force_controlled(build_model(lattice, case.material.params,
                                             Loading("tension", "bonded")))
        system = make_system(model)
        gauge = lateral_gauge(lattice, case.aggregates.d_max)
        cost = iteration_cost(system, 1e-3 * model.load_direction)
        system.destroy()
        problem = make_problem(model, lattice, gauge, gauge)
        res = follow_path(problem, PathSettings(control=control, max_steps=600))
        ratio = res.wall_time_s / max(res.iterations * cost, 1e-12)
        stop = "20 % post-peak" if "post-peak" in res.stop_reason else res.stop_reason[:60]
        print(f"| {control} | {stop} | {len(res.records)} | {res.iterations} | "
              f"{res.factorizations} | {res.wall_time_s:.1f} | {ratio:.2f} |")
        problem.destroy()


if __name__ == "__main__":
    main()
