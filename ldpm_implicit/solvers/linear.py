"""Linear solves through a PETSc KSP configured from the options database.

Defaults (pushed under the prefix only where the user set nothing): ``-ldpm_ksp_type preonly
-ldpm_pc_type lu`` with, on one rank and up to ``small_system()`` unknowns, PETSc's own LU in
the AMD ordering (``-ldpm_pc_factor_mat_solver_type petsc -ldpm_pc_factor_mat_ordering_type
amd``: on the 1656-DOF paper specimen a factorization and a solve took 1.2 ms against
MUMPS's 5 ms; the crossing depends on the BLAS that MUMPS's dense fronts run on: with
OpenBLAS an IMPL-EX run at 26 364 DOFs took 0.71 x the time with MUMPS, level at 14 874,
slower at 6612; with the reference BLAS 1.3 x at 26 364 and level at 105 687:
docs/benchmarks.md, "The factor package by size"), else the first factor package present of
mumps |
umfpack (serial) | superlu_dist (parallel) | petsc; MUMPS as the default without its scaling
(``-ldpm_mat_mumps_icntl_8 0``: faster, as accurate on these matrices), which a solve that
fails the check turns back on for good, saying so once. PETSc's LU does not pivot: where it
fails (a zero pivot, an inaccurate answer), the solver switches to the pivoting package for
good and says so once (``fallback_note``). Anything in PETSC_OPTIONS, on ``--petsc-options`` or in
the case file's ``[solver] petsc_options`` wins, e.g. ``-ldpm_ksp_type cg -ldpm_pc_type gamg``
(the rigid-body near null space is attached for GAMG). PETSc reuses the factorization while
the matrix is unchanged. A solve that does not converge raises SolverError with PETSc's
reason.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ..errors import OptionsError, SolverError  # noqa: F401  (raised here, caught by callers)

PREFIX = "ldpm_"

# PETSc's error codes (petscerror.h) that mean the options named something this build lacks
PETSC_INPUT_ERRORS = {86: "a type unknown to this PETSc build",
                      92: "its factor package is missing from this PETSc build"}


RESIDUAL_TOLERANCE = 1e-6    # backward error a solve must reach (iterative: 10 x its rtol)
SMALL_SYSTEM = 50000         # unknowns up to which PETSc's own LU is the serial default on
                             # the reference BLAS (faster at 26 364, level at 105 687) ...
SMALL_SYSTEM_FAST_BLAS = 10000   # ... and on an optimised one (MUMPS level at 14 874)
# MUMPS's scaling (ICNTL(8); its default 77 recomputes an automatic one at every numeric
# factorization) off where MUMPS is the default: 9-18 % off a factorization with its two
# solves on IMPL-EX's own matrices at 6612 to 105 687 unknowns, their residuals no larger
# (docs/benchmarks.md, "MUMPS's controls"); a solve that fails the backward-error check is
# factored again with MUMPS's automatic scaling
MUMPS_UNSCALED = {"mat_mumps_icntl_8": "0"}
MUMPS_SCALED = {"mat_mumps_icntl_8": "77"}
OPTIMISED_BLAS = ("openblas", "blis", "mkl", "atlas")
BLAS_NAMES = ("libblas", "libopenblas", "libblis", "libmkl_rt")   # as mapped into a process
# A factorization kept over many matrices (GMRES preconditioned by the LU of an earlier
# matrix, refactored when a solve takes more than ``-ldpm_lag_iterations`` N) is an option,
# off by default at every size: IMPL-EX's matrices change too much between its solves
# (N = 30: 977 factorizations for 1546 matrices on the paper specimen, 2.6 x the direct
# run's time; at 4 x its area 1247 for 1414, 2.7 x; GMRES + GAMG did not converge on the
# softened matrices): docs/benchmarks.md, "Linear solves by size"
KEPT_RTOL = 1e-9             # GMRES's relative residual on a kept factorization


def options_left(prefix: str = PREFIX) -> list[str]:
    """Options in PETSc's database that nothing has read (misspelt or meant for another
    solver), with ``prefix``; [] where PETSc's C library cannot be reached (then unchecked).
    petsc4py has no binding for PetscOptionsLeftGet: it is called through ctypes."""
    import ctypes

    from petsc4py import PETSc

    try:
        lib = ctypes.CDLL(PETSc.__file__)
        get, restore = lib.PetscOptionsLeftGet, lib.PetscOptionsLeftRestore
    except (OSError, AttributeError):   # pragma: no cover - a build without the symbols
        return []
    int_t = ctypes.c_int64 if np.dtype(PETSc.IntType).itemsize == 8 else ctypes.c_int32
    n = int_t(0)
    names = ctypes.POINTER(ctypes.c_char_p)()
    values = ctypes.POINTER(ctypes.c_char_p)()
    if get(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values)) != 0:
        return []   # pragma: no cover
    left = [names[k].decode() for k in range(n.value)]
    restore(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values))
    return [name for name in left if name.startswith(prefix)]


def factor_packages() -> list[str]:
    from petsc4py import PETSc

    names = {"mumps": "mumps", "suitesparse": "umfpack", "superlu_dist": "superlu_dist"}
    return [v for k, v in names.items() if PETSc.Sys.hasExternalPackage(k)]


@functools.cache
def blas_library() -> str:
    """The BLAS this process runs PETSc's factor packages on: the path of the libblas (else
    the OpenBLAS, BLIS or MKL library) mapped into it; "" where none is, or /proc/self/maps
    cannot be read (not Linux): then small_system() takes the reference BLAS's threshold."""
    from petsc4py import PETSc  # noqa: F401  (loads PETSc's libraries, its BLAS among them)

    try:
        with open("/proc/self/maps") as fh:
            return blas_among({line.split()[-1] for line in fh if "/lib" in line})
    except OSError:      # pragma: no cover - not Linux
        return ""


def blas_among(paths) -> str:
    """Of the libraries ``paths`` mapped into a process, the BLAS PETSc calls: a libblas
    first, else an OpenBLAS, BLIS or MKL library by name; never numpy's or scipy's own copy
    (a wheel's "<package>.libs/"), which PETSc does not use; "" if none."""
    names = [p for p in paths if Path(p).name.startswith(BLAS_NAMES) and ".libs/" not in p]
    names.sort(key=lambda p: (not Path(p).name.startswith("libblas"), p))
    return names[0] if names else ""


def small_system() -> int:
    """Unknowns up to which PETSc's own LU is the serial default: fewer where MUMPS's
    dense kernels run on an optimised BLAS (docs/benchmarks.md, "The factor package by
    size")."""
    fast = any(tag in blas_library().lower() for tag in OPTIMISED_BLAS)
    return SMALL_SYSTEM_FAST_BLAS if fast else SMALL_SYSTEM


def default_factor_package(parallel: bool, size: int = 0) -> str:
    """The factor package of the default LU: PETSc's own for a small serial system (the
    fastest there, docs/benchmarks.md), else the first pivoting package present."""
    if not parallel and 0 < size <= small_system():
        return "petsc"
    return pivoting_package(parallel)


def pivoting_package(parallel: bool) -> str:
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
        parallel = comm.getSize() > 1
        package = default_factor_package(parallel, A.getSize()[0])
        defaults = {"ksp_type": "preonly", "pc_type": "lu",
                    "pc_factor_mat_solver_type": package}
        # the default unpivoted LU, unless the user chose the solver: a failure switches to
        # the pivoting package
        chosen = any(k in (options or {}) or db.hasName(prefix + k)
                     for k in ("ksp_type", "pc_type", "pc_factor_mat_solver_type"))
        # a factorization kept over many matrices (``-ldpm_lag_iterations N``, 0: off)
        lag = (options or {}).get("lag_iterations")
        try:
            lag = int(lag) if lag is not None else db.getInt(prefix + "lag_iterations", 0)
        except (ValueError, PETSc.Error):
            lag = -1
        if lag < 0:
            raise OptionsError(f"PETSc option -{prefix}lag_iterations: must be an integer "
                               ">= 0 (0: a factorization of every matrix)")
        self.lag = lag
        if lag:
            defaults.update({"ksp_type": "gmres", "ksp_rtol": str(KEPT_RTOL),
                             "ksp_atol": "0", "ksp_max_it": str(lag),
                             "ksp_pc_side": "right", "ksp_norm_type": "unpreconditioned"})
        if package == "petsc" and not chosen:
            defaults["pc_factor_mat_ordering_type"] = "amd"
        # (the user's own -ldpm_mat_mumps_icntl_8 wins, as any option does)
        self._unscaled = (package == "mumps" and not chosen
                          and not any(db.hasName(prefix + k) or k in (options or {})
                                      for k in MUMPS_UNSCALED))
        if self._unscaled:
            defaults.update(MUMPS_UNSCALED)
        # priority: the user's database (command line, PETSC_OPTIONS) > case file > defaults
        pushed = []
        for key, value in {**defaults, **(options or {})}.items():
            if key != "lag_iterations" and not db.hasName(prefix + key):
                db[prefix + key] = value
                pushed.append(prefix + key)
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(prefix)
        # kept: the preconditioner is the factorization of P, a copy of A refreshed only
        # when a solve on it takes too many iterations
        self.P = A.duplicate(copy=True) if lag else None
        self.ksp.setOperators(A, self.P or A)
        self.factorizations = 0        # this process's, as PETSc made them
        self.krylov_iterations = 0
        self._factored_state = None    # A's state its factorization (or P's copy) is of
        if near_null_space:
            A.setNearNullSpace(PETSc.NullSpace().create(vectors=near_null_space, comm=comm))
        ksp_type = db.getString(prefix + "ksp_type", "preonly")
        pc_type = db.getString(prefix + "pc_type", "lu")
        known_ksp = {v for k, v in vars(PETSc.KSP.Type).items() if not k.startswith("_")}
        known_pc = {v for k, v in vars(PETSc.PC.Type).items() if not k.startswith("_")}
        try:
            if ksp_type not in known_ksp or pc_type not in known_pc:
                bad = "ksp_type" if ksp_type not in known_ksp else "pc_type"
                value = ksp_type if bad == "ksp_type" else pc_type
                raise OptionsError(f"PETSc option -{prefix}{bad} {value}: unknown "
                                   f"{bad[:-5].upper()} type")
            try:
                self.ksp.setFromOptions()
            except PETSc.Error as exc:
                raise OptionsError(f"PETSc options under -{prefix}: rejected by PETSc (error "
                                   f"{exc.ierr}: a value of the wrong kind, e.g. a number "
                                   "given as text)") from None
        except OptionsError:
            self._forget(pushed)
            raise
        # kept until the first solve (the factor package reads its options there), then
        # checked for any nothing read, and removed: the database as the user left it
        self._pushed = pushed
        self._defaults = {prefix + k for k in defaults if k not in (options or {})}
        self.ksp.setErrorIfNotConverged(False)
        self._checked = False
        fallback = pivoting_package(parallel)
        self._fallback = (fallback if package == "petsc" and not chosen
                          and fallback != "petsc" else None)
        self.fallback_note: str | None = None
        self._r = None                 # the check's residual vector, made at the first solve
        self._norm: tuple[int, float] | None = None    # (matrix state, ||A||_inf)

    @property
    def description(self) -> str:
        pc = self.ksp.getPC()
        if pc.getType() in ("lu", "cholesky"):
            try:
                package = pc.getFactorSolverType()
            except Exception:  # pragma: no cover - not set up yet
                package = "?"
            if self.P is not None:
                return (f"{self.ksp.getType()}+{pc.getType()}/{package} (factorization kept "
                        f"up to {self.lag} iterations)")
            return f"{pc.getType()}/{package}"
        return f"{self.ksp.getType()}+{pc.getType()}"

    def solve(self, b, x) -> int:
        """Solve A x = b; returns the iteration count, raises SolverError on failure."""
        if self.P is not None:
            return self._solve_kept(b, x)
        state = self.A.stateGet()
        if state != self._factored_state:
            self.factorizations += 1
            self._factored_state = state
        try:
            return self._solve(b, x)
        except OptionsError:
            raise
        except SolverError as exc:
            if self._unscaled:
                return self._solve_scaled(b, x, exc)
            if self._fallback is None:
                raise
            package, self._fallback = self._fallback, None
            self.ksp.getPC().setFactorSolverType(package)
            self.fallback_note = (f"PETSc's LU (no pivoting) failed ({exc}); {package} for "
                                  "the rest of the run")
            return self._solve(b, x)

    def _solve_scaled(self, b, x, exc: SolverError) -> int:
        """The failed solve again, and every later one, on a factorization with MUMPS's
        automatic scaling (the failure reset the KSP: the next set-up reads the option)."""
        from petsc4py import PETSc

        self._unscaled = False
        db = PETSc.Options()
        keys = [self.ksp.getOptionsPrefix() + k for k in MUMPS_SCALED]
        for key, value in zip(keys, MUMPS_SCALED.values()):
            db[key] = value
        try:
            its = self._solve(b, x)
        finally:
            self._forget(keys)
        self.fallback_note = (f"MUMPS without scaling failed ({exc}); its automatic scaling "
                              "for the rest of the run")
        return its

    def _solve_kept(self, b, x) -> int:
        """GMRES on A with the factorization of P (an earlier A); where it fails or takes
        more than ``lag`` iterations, P takes A's values (a new factorization) and the solve
        is repeated (then one or two iterations)."""
        fresh = self._factored_state is None
        if fresh:
            self._refresh()
        try:
            its = self._solve(b, x)
        except SolverError:
            if fresh or self._factored_state == self.A.stateGet():
                raise              # on the factorization of this very matrix: a failure
            self._refresh()
            its = self._solve(b, x)
        self.krylov_iterations += its
        return its

    def _refresh(self) -> None:
        from petsc4py import PETSc

        self.A.copy(self.P, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        self.P.stateIncrease()
        self._factored_state = self.A.stateGet()
        self.factorizations += 1

    def _solve(self, b, x) -> int:
        from petsc4py import PETSc

        try:
            self.ksp.solve(b, x)
        except PETSc.Error as exc:
            self._reset()
            if exc.ierr in PETSC_INPUT_ERRORS:      # the options asked for what is not here
                raise OptionsError(f"linear solver {self.description}: "
                                   f"{PETSC_INPUT_ERRORS[exc.ierr]} (PETSc error {exc.ierr}; "
                                   "-ldpm_pc_factor_mat_solver_type mumps, umfpack, "
                                   "petsc ...)") from None
            raise SolverError(f"linear solve failed ({self.description}): PETSc error "
                              f"{exc.ierr}; the system is probably singular (a body without "
                              "supports or facets)") from None
        if not self._checked:     # the factor package reads its options at the first solve
            self._checked = True
            left = [n for n in options_left() if n not in self._defaults]
            self._forget(self._pushed)
            if left:
                raise OptionsError(f"PETSc option(s) {', '.join('-' + n for n in left)}: not "
                                   f"used by {self.description} (misspelt, or for another "
                                   "solver)")
        reason = self.ksp.getConvergedReason()
        x_ok = bool(np.all(np.isfinite(x.getArray())))
        if reason > 0 and x_ok:
            # the true residual, as a normwise backward error ||b - A x|| / (||A|| ||x|| +
            # ||b||): a KSP reports success on its own terms (preonly with a Jacobi PC
            # "converges" at once to a wrong answer); the backward error does not grow
            # with the conditioning of a softened lattice
            if self._r is None:
                self._r = b.duplicate()
            r = self._r
            self.A.mult(x, r)
            r.aypx(-1.0, b)
            inf = PETSc.NormType.NORM_INFINITY
            scale = self._norm_A() * x.norm(inf) + b.norm(inf)
            err = r.norm(inf) / scale if scale > 0 else 0.0
            tol = RESIDUAL_TOLERANCE if self.ksp.getType() == "preonly" else max(
                RESIDUAL_TOLERANCE, 10.0 * self.ksp.getTolerances()[0])
            if not err <= tol:
                self._reset()
                raise SolverError(f"linear solve inaccurate ({self.description}): backward "
                                  f"error {err:.1e} > {tol:.0e}; choose another "
                                  "-ldpm_ksp_type/-ldpm_pc_type")
        if reason <= 0 or not x_ok:
            self._reset()
            names = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                     if isinstance(v, int)}
            raise SolverError(f"linear solve failed ({self.description}): "
                              f"{names.get(reason, reason)}; the system is probably singular "
                              "(a body without supports or facets)")
        return self.ksp.getIterationNumber()

    def _norm_A(self) -> float:
        """||A||_inf, computed once per matrix (the check runs at every solve, two or more a
        factorization)."""
        from petsc4py import PETSc

        state = self.A.stateGet()
        if self._norm is None or self._norm[0] != state:
            self._norm = (state, self.A.norm(PETSc.NormType.NORM_INFINITY))
        return self._norm[1]

    @staticmethod
    def _forget(keys) -> None:
        from petsc4py import PETSc

        db = PETSc.Options()
        for key in keys:
            if db.hasName(key):
                db.delValue(key)

    def _reset(self) -> None:
        """Forget a failed factorization, so that the next matrix is factored afresh."""
        self.ksp.reset()
        self.ksp.setOperators(self.A, self.P or self.A)
        self._factored_state = None if self.P is None else self._factored_state

    def destroy(self) -> None:
        if not self._checked:
            self._forget(self._pushed)
        if self._r is not None:
            self._r.destroy()
        if self.P is not None:
            self.P.destroy()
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
