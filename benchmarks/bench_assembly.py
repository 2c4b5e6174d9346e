"""Assembly per Newton iteration against one factorization, and each factor package's time.

For the paper specimen (circles) and a 4 x 4 larger (16 x area) one, LDPM law at a strained
state: facet-law pass + internal force + tangent assembly, vs factorization + solve; and the
tangent's values by the compiled kernel (ldpm_implicit/mechanics/kernels.py) against the same
sum in numpy (batched matmul and a bincount into the slots), timed alternately.
Run: .venv/bin/python benchmarks/bench_assembly.py
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.config import read_case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.mechanics.loading import Loading  # noqa: E402
from ldpm_implicit.mechanics.model import build_model  # noqa: E402
from ldpm_implicit.solvers.linear import (  # noqa: E402
    LinearSolver,
    default_factor_package,
    factor_packages,
)
from ldpm_implicit.solvers.static import make_system, respond  # noqa: E402
from ldpm_implicit.tessellation import tessellate  # noqa: E402


def default_package(n: int) -> str:
    """The name in the table of the default factorization for n unknowns (serial)."""
    package = default_factor_package(False, n)
    return "petsc (amd)" if package == "petsc" else package


def best(fn, repeats=5):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    print("| specimen | DOFs | points | assembly: force + tangent (s) | iteration: strains + "
          "facet law + assembly (s) | factorization + solve (s) | assembly / factorization | "
          "per package: factor + solve (s) | tangent values: numpy / kernel (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scale in (1, 2, 4):
        print(measure(scale))


def numpy_tangent_values(asm, D):
    """The tangent's CSR values as the kernel sums them, in numpy (its form until the
    kernel): K_e = w B^T (D_2x2 B + D_V G) by batched matmul, summed by bincount."""
    DB = D[:, :, :2] @ asm._B
    DB += D[:, :, 2:3] * asm._G[:, None, :]
    Ke = asm._wBt @ DB
    return np.bincount(asm._slot, Ke.reshape(-1), asm._nslots + 1)[:-1]


def tangent_ab(asm, D, rounds: int = 20, calls: int = 50) -> tuple[float, float]:
    """Best per-call time (s) of the numpy sum and of the kernel, in alternating rounds."""
    from ldpm_implicit.mechanics.kernels import tangent_values

    Dc = np.ascontiguousarray(D)
    kernel = lambda: tangent_values(Dc, asm._B, asm._G, asm._wBt, asm._slot,  # noqa: E731
                                    asm._nslots)
    if not np.allclose(kernel(), numpy_tangent_values(asm, D), rtol=1e-12, atol=1e-9):
        raise AssertionError("the kernel's tangent is not numpy's")
    a, b = [], []
    for _ in range(rounds):
        for times, fn in ((a, lambda: numpy_tangent_values(asm, D)), (b, kernel)):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times.append((time.perf_counter() - t0) / calls)
    return min(a), min(b)


def measure(scale: int) -> str:
    """One table row for the circles specimen scaled by ``scale`` in both directions."""
    case = read_case(ROOT / "cases" / "paper_circles.toml")
    case = dataclasses.replace(case, specimen=dataclasses.replace(
        case.specimen, width=scale * 150.0, height=scale * 300.0))
    meso, _ = generate_mesostructure(case)
    lattice = tessellate(case, meso)
    model = build_model(lattice, case.material.params, Loading("compression", "bonded"))
    system = make_system(model)
    q = 2e-4 * 300 * scale * model.load_direction
    asm = system.assembler
    t_iter = best(lambda: respond(system, q))
    _, res = respond(system, q)
    t_asm = best(lambda: (asm.internal_force(res.sigma_N, res.sigma_T),
                          asm.tangent(res.tangent)))
    per_package = {}
    choices = {"petsc (amd)": {"pc_factor_mat_solver_type": "petsc",
                               "pc_factor_mat_ordering_type": "amd"},
               "petsc (nd)": {"pc_factor_mat_solver_type": "petsc"}}
    choices.update({p: {"pc_factor_mat_solver_type": p} for p in factor_packages()
                    if p != "superlu_dist"})
    for package, options in choices.items():
        tag = package.replace(" (", "_").rstrip(")")        # an options prefix of its own
        solver = LinearSolver(asm.A, options, prefix=f"bench_{tag}_")
        asm.set_rhs(np.ones(asm.n_free))

        def factor_and_solve(solver=solver):
            asm.A.assemble()
            asm.A.shift(0.0)            # a new matrix state: forces refactorization
            solver.solve(asm.b, asm.x)

        per_package[package] = best(factor_and_solve, 3)
        solver.destroy()
    t_fac = per_package[default_package(asm.n_free)]
    t_np, t_kernel = tangent_ab(asm, res.tangent)
    pk = ", ".join(f"{k} {v:.3f}" for k, v in per_package.items())
    system.destroy()
    return (f"| circles {150 * scale} x {300 * scale} | {asm.n_free} | {model.kin.n_points} | "
            f"{t_asm:.4f} | {t_iter:.4f} | {t_fac:.4f} | {t_asm / t_fac:.2f} | {pk} | "
            f"{1e3 * t_np:.2f} / {1e3 * t_kernel:.2f} |")


if __name__ == "__main__":
    main()
