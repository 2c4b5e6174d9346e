"""Linear solves through a PETSc KSP configured from the options database.

Defaults (pushed under the prefix only where the user set nothing): ``-ldpm_ksp_type preonly
-ldpm_pc_type lu -ldpm_pc_factor_mat_solver_type <mumps | umfpack | petsc>``, the first factor
package present. Anything in PETSC_OPTIONS, on ``--petsc-options`` or in the case file's
``[solver] petsc_options`` wins, e.g. ``-ldpm_ksp_type cg -ldpm_pc_type gamg`` (the rigid-body
near null space is attached for GAMG). PETSc reuses the factorization while the matrix is
unchanged. A solve that does not converge raises SolverError with PETSc's reason.
"""

from __future__ import annotations

import numpy as np

PREFIX = "ldpm_"


class SolverError(RuntimeError):
    """A solve failed (singular system, divergence); the message says why."""


def factor_packages() -> list[str]:
    from petsc4py import PETSc

    names = {"mumps": "mumps", "suitesparse": "umfpack", "superlu_dist": "superlu_dist"}
    return [v for k, v in names.items() if PETSc.Sys.hasExternalPackage(k)]


def default_factor_package(parallel: bool) -> str:
    present = factor_packages()
    if "mumps" in present:
        return "mumps"
    if not parallel and "umfpack" in present:
        return "umfpack"
    if parallel and "superlu_dist" in present:
        return "superlu_dist"
    return "petsc"


class LinearSolver:
    """A KSP on the matrix A with options prefix ``PREFIX``."""

    def __init__(self, A, options: dict[str, str] | None = None,
                 near_null_space: list | None = None, prefix: str = PREFIX):
        from petsc4py import PETSc

        self.A = A
        comm = A.getComm()
        db = PETSc.Options()
        defaults = {"ksp_type": "preonly", "pc_type": "lu",
                    "pc_factor_mat_solver_type": default_factor_package(comm.getSize() > 1)}
        # priority: the user's database (command line, PETSC_OPTIONS) > case file > defaults
        pushed = []
        for key, value in {**defaults, **(options or {})}.items():
            if not db.hasName(prefix + key):
                db[prefix + key] = value
                pushed.append(prefix + key)
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(prefix)
        self.ksp.setOperators(A)
        if near_null_space:
            A.setNearNullSpace(PETSc.NullSpace().create(vectors=near_null_space, comm=comm))
        self.ksp.setFromOptions()
        for key in pushed:        # leave the database as the user left it
            db.delValue(key)
        self.ksp.setErrorIfNotConverged(False)

    @property
    def description(self) -> str:
        pc = self.ksp.getPC()
        if pc.getType() in ("lu", "cholesky"):
            try:
                package = pc.getFactorSolverType()
            except Exception:  # pragma: no cover - not set up yet
                package = "?"
            return f"{pc.getType()}/{package}"
        return f"{self.ksp.getType()}+{pc.getType()}"

    def solve(self, b, x) -> int:
        """Solve A x = b; returns the iteration count, raises SolverError on failure."""
        from petsc4py import PETSc

        try:
            self.ksp.solve(b, x)
        except PETSc.Error as exc:
            self._reset()
            raise SolverError(f"linear solve failed ({self.description}): PETSc error "
                              f"{exc.ierr}; the system is probably singular (a body without "
                              "supports or facets)") from None
        reason = self.ksp.getConvergedReason()
        if reason <= 0 or not np.all(np.isfinite(x.getArray())):
            self._reset()
            names = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                     if isinstance(v, int)}
            raise SolverError(f"linear solve failed ({self.description}): "
                              f"{names.get(reason, reason)}; the system is probably singular "
                              "(a body without supports or facets)")
        return self.ksp.getIterationNumber()

    def _reset(self) -> None:
        """Forget a failed factorization, so that the next matrix is factored afresh."""
        self.ksp.reset()
        self.ksp.setOperators(self.A)

    def destroy(self) -> None:
        self.ksp.destroy()


def rigid_body_modes(reference: np.ndarray, free: np.ndarray, row_range, comm):
    """Orthonormal (1,0,0), (0,1,0), (-y, x, 1) per body, restricted to the free DOFs, as
    PETSc Vecs in the matrix row layout (GAMG's near null space)."""
    from petsc4py import PETSc

    nb = len(reference)
    modes = np.zeros((3, 3 * nb))
    modes[0, 0::3] = 1.0
    modes[1, 1::3] = 1.0
    modes[2, 0::3] = -reference[:, 1]
    modes[2, 1::3] = reference[:, 0]
    modes[2, 2::3] = 1.0
    q, _ = np.linalg.qr(modes[:, free].T)
    r0, r1 = row_range
    vecs = []
    for k in range(3):
        v = PETSc.Vec().createMPI((r1 - r0, len(free)), comm=comm)
        v.setArray(q[r0:r1, k])
        vecs.append(v)
    return vecs
