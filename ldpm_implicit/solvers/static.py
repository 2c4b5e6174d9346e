"""A loaded model on PETSc: internal force, tangent and linear solves for the drivers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mechanics.assembly import Assembler
from ..mechanics.facet_law import FacetResponse, FacetState
from ..mechanics.model import Model, evaluate
from .linear import LinearSolver, SolverError, rigid_body_modes


@dataclass
class System:
    """Model + assembler + linear solver. ``state`` is this rank's committed facet state;
    ``held``, if set, the history an explicit-softening step holds (respond)."""

    model: Model
    assembler: Assembler
    solver: LinearSolver
    state: FacetState
    held: FacetState | None = None

    @property
    def points(self) -> np.ndarray:
        return self.assembler.points

    def destroy(self) -> None:
        self.solver.destroy()
        self.assembler.destroy()


def make_system(model: Model, petsc_options: dict[str, str] | None = None, comm=None) -> System:
    extra = model.region.K if model.region is not None else None
    asm = Assembler(model.kin, model.prescribed, comm, extra)
    if asm.n_free == 0:
        raise SolverError("no free degrees of freedom")
    modes = None
    if (petsc_options or {}).get("pc_type") == "gamg" or _db_wants_gamg():
        modes = rigid_body_modes(model.kin.reference, asm.free, asm.row_range, asm.comm)
    solver = LinearSolver(asm.A, petsc_options, near_null_space=modes)
    return System(model, asm, solver, FacetState.virgin(len(asm.points)))


def _db_wants_gamg() -> bool:
    from petsc4py import PETSc

    from .linear import PREFIX

    db = PETSc.Options()
    return db.hasName(PREFIX + "pc_type") and db.getString(PREFIX + "pc_type") == "gamg"


def respond(system: System, q: np.ndarray, tangent: str = "consistent",
            frozen_history: bool = False, viscosity: float = 0.0, assemble: bool = True
            ) -> tuple[np.ndarray, FacetResponse]:
    """Internal force (all DOFs, every rank) at q and this rank's facet response (trial);
    frozen_history: the tensile maxima held at the committed state's (facet_response), or at
    ``system.held``'s (the committed state with extrapolated maxima). The tangent (unless
    "none") goes into the system's matrix, or only into the response (assemble=False).

    viscosity c > 0 adds a facet stress c C (e - e_n), C = diag(E0, alpha E0), e_n the
    committed strains, to the force and c C to the tangent, not to the response: the
    pseudo-time damping of the relaxation steps (driver.py)."""
    pts = system.points
    strains = system.assembler.strains(q)
    history = system.held if frozen_history and system.held is not None else system.state
    res = evaluate(system.model, strains, history, pts, tangent, frozen_history)
    sN, sT, D = res.sigma_N, res.sigma_T, res.tangent
    if viscosity > 0:
        p = system.model.params
        kN, kT = viscosity * p.E0, viscosity * p.alpha * p.E0
        sN = sN + kN * (strains[0] - system.state.eps_N)
        sT = sT + kT * (strains[1] - system.state.eps_T)
        if D is not None:
            D = D.copy()
            D[:, 0, 0] += kN
            D[:, 1, 1] += kT
    f = system.assembler.internal_force(sN, sT)
    if system.model.region is not None:       # the elastic continuum around the lattice
        f = f + system.model.region.force(q)
    if tangent != "none" and assemble:
        system.assembler.tangent(D)
    return f, res


def solve_free(system: System, rhs_free: np.ndarray) -> np.ndarray:
    """Solve K dq = rhs on the free DOFs with the last assembled tangent."""
    asm = system.assembler
    asm.set_rhs(rhs_free)
    system.solver.solve(asm.b, asm.x)
    return asm.gather_solution()


def elastic_solution(system: System, magnitude: float) -> dict:
    """The linear solution for a top-platen displacement of ``magnitude`` mm (the loading
    gives its sign)."""
    model, asm = system.model, system.assembler
    q = magnitude * model.load_direction
    f, _ = respond(system, q)
    dq = solve_free(system, -f[asm.free])
    q[asm.free] += dq
    f, res = respond(system, q, tangent="none")
    return {"q": q, "f": f, "response": res}


def apparent_elastic(lattice, q: np.ndarray, f: np.ndarray, model: Model) -> dict[str, float]:
    """E (MPa) = (top reaction / width) / (d / height) (signs cancel: positive in tension and
    compression); nu from area-weighted least-squares slopes of the cells' u(x) and v(y)."""
    n = lattice.n_cells
    d = q[model.top_v_dof]
    reaction = f[model.top_v_dof]
    stress, strain = reaction / lattice.width, d / lattice.height
    u, v = q[0:3 * n:3], q[1:3 * n:3]
    w = lattice.cell_area
    x, y = lattice.centres.T

    def slope(a, b):
        am, bm = np.average(a, weights=w), np.average(b, weights=w)
        return np.sum(w * (a - am) * (b - bm)) / np.sum(w * (a - am) ** 2)

    exx, eyy = slope(x, u), slope(y, v)
    return {"E_apparent": float(stress / strain), "nu_apparent": float(-exx / eyy),
            # the load point's stiffness, N/mm per mm of thickness (a beam's, a disk's)
            "stiffness": float(abs(reaction / d)),
            "axial_strain": float(strain), "axial_stress": float(stress),
            "reaction_top": float(reaction), "reaction_bottom": float(f[model.top_v_dof - 3])}
