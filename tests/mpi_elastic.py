"""Run under mpiexec by test_mechanics.py: the elastic solution and one LDPM tangent/force
assembly of a small specimen; rank 0 writes them to the .npz file given as argument."""

import sys

import numpy as np

from ldpm_implicit.config import parse_case
from ldpm_implicit.geometry import generate_mesostructure
from ldpm_implicit.mechanics.loading import Loading
from ldpm_implicit.mechanics.model import build_model
from ldpm_implicit.mechanics.params import FacetParams
from ldpm_implicit.solvers.static import elastic_solution, make_system, respond, solve_free
from ldpm_implicit.tessellation import grid_tessellation

CASE = {"seed": 4, "specimen": {"width": 40.0, "height": 60.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.3,
                       "elongation": {"mean": 2.0}}}


def compute(comm=None):
    meso = generate_mesostructure(parse_case(CASE))[0]
    lattice = grid_tessellation(meso, 0.4)
    out = {}
    for platens in ("frictionless", "bonded"):
        model = build_model(lattice, FacetParams(), Loading("compression", platens),
                            elastic=True)
        system = make_system(model, {"pc_factor_mat_solver_type": "mumps"}, comm)
        out[f"q_{platens}"] = elastic_solution(system, 0.02)["q"]
        system.destroy()
    # nonlinear: a tangent solve at a strained state (law evaluated per rank)
    model = build_model(lattice, FacetParams(), Loading("tension", "bonded"))
    system = make_system(model, {"pc_factor_mat_solver_type": "mumps"}, comm)
    q = 0.01 * model.load_direction
    f, _ = respond(system, q)
    out["f_ldpm"] = f
    out["dq_ldpm"] = solve_free(system, -f[system.assembler.free])
    system.destroy()
    return out


if __name__ == "__main__":
    from petsc4py import PETSc

    result = compute()
    if PETSc.COMM_WORLD.getRank() == 0:
        np.savez(sys.argv[1], size=PETSc.COMM_WORLD.getSize(), **result)
