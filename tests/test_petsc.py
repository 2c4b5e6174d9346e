"""The PETSc stack: import, AIJ assembly, a direct solve; which factor packages exist."""

import numpy as np


def test_petsc_assembles_and_solves_directly(capsys):
    from petsc4py import PETSc

    n = 50
    A = PETSc.Mat().createAIJ([n, n], nnz=3)
    for i in range(n):  # 1D Laplacian with a Dirichlet end: SPD
        A.setValue(i, i, 2.0)
        if i > 0:
            A.setValue(i, i - 1, -1.0)
        if i < n - 1:
            A.setValue(i, i + 1, -1.0)
    A.assemble()
    x_exact = np.linspace(1.0, 2.0, n)
    b = A.createVecLeft()
    A.mult(PETSc.Vec().createWithArray(x_exact), b)
    ksp = PETSc.KSP().create()
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    x = A.createVecRight()
    ksp.solve(b, x)
    assert ksp.getConvergedReason() > 0
    assert np.allclose(x.getArray(), x_exact, rtol=1e-12, atol=1e-12)
    present = [p for p in ("mumps", "suitesparse", "superlu", "superlu_dist")
               if PETSc.Sys.hasExternalPackage(p)]
    with capsys.disabled():
        print(f"\nPETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}; factor packages: "
              f"{', '.join(present) or 'none (PETSc native LU only)'}")


def _swap_pairs(n: int):
    """A = blocks [[0, 1], [2, 0]]: non-singular, but every LU without pivoting meets a zero
    pivot at once."""
    from petsc4py import PETSc

    A = PETSc.Mat().createAIJ([n, n], nnz=2)
    for i in range(0, n, 2):
        A.setValue(i, i + 1, 1.0)
        A.setValue(i + 1, i, 2.0)
    A.assemble()
    return A


def test_default_lu_falls_back_to_a_pivoting_package_and_says_so():
    import pytest

    from ldpm_implicit.solvers.linear import LinearSolver, SolverError, pivoting_package

    if pivoting_package(False) == "petsc":
        pytest.skip("no pivoting factor package in this PETSc")
    A = _swap_pairs(6)
    solver = LinearSolver(A, prefix="fallback_test_")
    assert solver.description.endswith("/petsc")          # the small serial default
    b, x = A.createVecLeft(), A.createVecRight()
    b.setArray(np.arange(1.0, 7.0))
    solver.solve(b, x)
    # A x = b: x[i + 1] = b[i], 2 x[i] = b[i + 1]
    assert np.allclose(x.getArray(), [1.0, 1.0, 2.0, 3.0, 3.0, 5.0], rtol=1e-12)
    assert not solver.description.endswith("/petsc")
    assert solver.fallback_note and "no pivoting" in solver.fallback_note
    solver.destroy()
    # the user's own choice is kept: no silent switch, the failure is raised
    chosen = LinearSolver(_swap_pairs(6), {"pc_factor_mat_solver_type": "petsc"},
                          prefix="fallback_chosen_")
    with pytest.raises(SolverError):
        chosen.solve(b, x)
    chosen.destroy()


def _laplacian(n: int, shift: float = 0.0):
    from petsc4py import PETSc

    A = PETSc.Mat().createAIJ([n, n], nnz=3)
    for i in range(n):
        A.setValue(i, i, 2.0 + shift)
        if i > 0:
            A.setValue(i, i - 1, -1.0)
        if i < n - 1:
            A.setValue(i, i + 1, -1.0)
    A.assemble()
    return A


def test_a_kept_factorization_serves_nearby_matrices_and_is_refreshed_past_its_lag():
    """-ldpm_lag_iterations N: GMRES on the LU of an earlier matrix; a matrix a few entries
    away is solved on it in a few iterations (no new factorization), one far away takes a
    new factorization when N iterations are not enough; every answer to 1e-9."""
    import pytest
    from petsc4py import PETSc

    from ldpm_implicit.errors import OptionsError
    from ldpm_implicit.solvers.linear import LinearSolver

    n = 400
    A = _laplacian(n)
    solver = LinearSolver(A, {"lag_iterations": "8"}, prefix="kept_test_")
    assert "factorization kept up to 8 iterations" in solver.description
    rng = np.random.default_rng(0)
    x_exact = rng.standard_normal(n)

    def solve():
        b, x = A.createVecLeft(), A.createVecRight()
        A.mult(PETSc.Vec().createWithArray(x_exact), b)
        its = solver.solve(b, x)
        assert np.allclose(x.getArray(), x_exact, rtol=1e-8, atol=1e-8)
        return its

    assert solve() <= 1 and solver.factorizations == 1
    for i in (17, 200, 301):               # three entries moved: a rank-3 change
        A.setValue(i, i, 2.5)
    A.assemble()
    its = solve()
    assert solver.factorizations == 1 and 1 < its <= 8
    A.shift(0.7)        # every diagonal entry: beyond 8 iterations from the kept LU
    A.assemble()
    solve()
    assert solver.factorizations == 2
    solver.destroy()
    with pytest.raises(OptionsError, match="lag_iterations"):
        LinearSolver(_laplacian(10), {"lag_iterations": "-1"}, prefix="kept_bad_")
    with pytest.raises(OptionsError, match="lag_iterations"):
        LinearSolver(_laplacian(10), {"lag_iterations": "many"}, prefix="kept_bad2_")


def test_the_direct_default_counts_one_factorization_a_matrix():
    from ldpm_implicit.solvers.linear import LinearSolver

    A = _laplacian(50)
    solver = LinearSolver(A, prefix="count_test_")
    b, x = A.createVecLeft(), A.createVecRight()
    b.set(1.0)
    for _ in range(3):
        solver.solve(b, x)
    assert solver.factorizations == 1
    A.shift(0.1)
    A.assemble()
    solver.solve(b, x)
    assert solver.factorizations == 2
    solver.destroy()


def test_the_default_factor_package_follows_the_blas(monkeypatch):
    """PETSc's own LU up to 50 000 unknowns on the reference BLAS, up to 10 000 on an
    optimised one (MUMPS's dense fronts run on it: docs/benchmarks.md)."""
    from pathlib import Path

    from ldpm_implicit.solvers import linear

    if Path("/proc/self/maps").exists():           # Linux: PETSc's BLAS is mapped
        assert Path(linear.blas_library()).name.startswith(linear.BLAS_NAMES)
    reference = "/usr/lib/x86_64-linux-gnu/blas/libblas.so.3"
    openblas = "/usr/lib/x86_64-linux-gnu/openblas-serial/libblas.so.3"
    numpys = ".venv/lib/python3.11/site-packages/numpy.libs/libopenblas64_p-r0.so"
    # the libblas PETSc links, before its OpenBLAS core and never numpy's own copy
    assert linear.blas_among({numpys, reference, "/usr/lib/libm.so.6"}) == reference
    assert linear.blas_among({numpys, "/usr/lib/x86_64-linux-gnu/openblas-serial/"
                              "libopenblas-r0.3.21.so", openblas}) == openblas
    assert linear.blas_among({numpys, "/usr/lib/libm.so.6"}) == ""
    for path, small in ((reference, 50000), (openblas, 10000)):
        monkeypatch.setattr(linear, "blas_library", lambda p=path: p)
        assert linear.small_system() == small
        assert linear.default_factor_package(False, small) == "petsc"
        assert linear.default_factor_package(False, small + 1) == linear.pivoting_package(False)
        assert linear.default_factor_package(True, 100) == linear.pivoting_package(True)


def _mumps_by_default(monkeypatch):
    """The serial default made MUMPS at any size (its threshold lowered), or skip."""
    import pytest

    from ldpm_implicit.solvers import linear

    if "mumps" not in linear.factor_packages():
        pytest.skip("no MUMPS in this PETSc")
    monkeypatch.setattr(linear, "small_system", lambda: 10)
    return linear


def test_mumps_as_the_default_runs_without_its_scaling_unless_the_user_says(monkeypatch):
    """ICNTL(8) = 0 where MUMPS is the default (docs/benchmarks.md: 9-18 % off a
    factorization); the user's ICNTL(8), or MUMPS chosen by name, keeps MUMPS's own 77."""
    from petsc4py import PETSc

    linear = _mumps_by_default(monkeypatch)
    A = _laplacian(50)
    x_exact = np.linspace(1.0, 2.0, 50)
    b, x = A.createVecLeft(), A.createVecRight()
    for options, icntl_8 in ((None, 0), ({"mat_mumps_icntl_8": "77"}, 77),
                             ({"pc_factor_mat_solver_type": "mumps"}, 77)):
        solver = linear.LinearSolver(A, options, prefix="mumps_scaling_test_")
        A.mult(PETSc.Vec().createWithArray(x_exact), b)
        solver.solve(b, x)
        assert solver.description == "lu/mumps"
        assert solver.ksp.getPC().getFactorMatrix().getMumpsIcntl(8) == icntl_8, options
        assert np.allclose(x.getArray(), x_exact, rtol=1e-12)
        assert solver.fallback_note is None
        solver.destroy()


def test_an_unscaled_mumps_solve_that_fails_its_check_is_factored_again_scaled(monkeypatch):
    """A failed solve (here made to fail once, as the backward-error check fails) is solved
    again on a factorization with MUMPS's automatic scaling, kept for the run, and said."""
    from petsc4py import PETSc

    linear = _mumps_by_default(monkeypatch)
    A = _laplacian(50, shift=0.5)
    solver = linear.LinearSolver(A, prefix="mumps_rescale_test_")
    real, calls = solver._solve, []

    def failing_once(b, x):
        calls.append(solver.ksp.getPC().getFactorSolverType())
        if len(calls) == 1:
            real(b, x)
            solver._reset()
            raise linear.SolverError("linear solve inaccurate (lu/mumps): backward error "
                                     "1.0e-03 > 1e-06")
        return real(b, x)

    solver._solve = failing_once
    b, x = A.createVecLeft(), A.createVecRight()
    b.set(1.0)
    solver.solve(b, x)
    assert len(calls) == 2
    assert solver.ksp.getPC().getFactorMatrix().getMumpsIcntl(8) == 77
    assert solver.fallback_note and "automatic scaling" in solver.fallback_note
    r = b.duplicate()
    A.mult(x, r)
    r.axpy(-1.0, b)
    assert r.norm() <= 1e-12 * b.norm()
    # the option it set for that factorization is gone from the database again
    assert not PETSc.Options().hasName("mumps_rescale_test_mat_mumps_icntl_8")
    solver.destroy()
