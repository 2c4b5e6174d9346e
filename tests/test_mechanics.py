"""Mechanics core (paper section 5): kinematics, PETSc assembly, elastic solution, MPI."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_FAMILIES

from ldpm_implicit.mechanics.facet_law import FacetState
from ldpm_implicit.mechanics.kinematics import build_kinematics, rigid_map
from ldpm_implicit.mechanics.loading import Loading
from ldpm_implicit.mechanics.model import affine_elastic_constants, build_model
from ldpm_implicit.mechanics.params import FacetParams
from ldpm_implicit.solvers.linear import SolverError
from ldpm_implicit.solvers.static import (
    apparent_elastic,
    elastic_solution,
    make_system,
    respond,
)
from ldpm_implicit.tessellation import Lattice, grid_tessellation, tessellate

P = FacetParams()


@pytest.fixture(scope="module")
def small_lattice():
    sys.path.insert(0, str(Path(__file__).parent))
    from mpi_elastic import CASE

    from ldpm_implicit.config import parse_case
    from ldpm_implicit.geometry import generate_mesostructure

    return grid_tessellation(generate_mesostructure(parse_case(CASE))[0], 0.4)


def affine_dofs(lattice, eps, omega, n_bodies):
    """Cell DOFs of u(x) = (eps + W) x with the matching rigid rotation omega per body."""
    ref = np.concatenate([lattice.centres, [[0.5 * lattice.width, 0.0],
                                            [0.5 * lattice.width, lattice.height]]])
    W = np.array([[0.0, -omega], [omega, 0.0]])
    q = np.zeros(3 * n_bodies)
    disp = ref @ (eps + W).T
    q[0::3], q[1::3], q[2::3] = disp[:, 0], disp[:, 1], omega
    return q


def test_patch_test_strut_aligned_network():
    """Facets normal to their struts (a regular square array): eps_N = n.eps.n, eps_T = t.eps.n."""
    k = 5
    xs, ys = np.meshgrid(np.arange(k) * 2.0 + 1, np.arange(k) * 2.0 + 1)
    centres = np.column_stack([xs.ravel(), ys.ravel()])
    pairs, normals, mids = [], [], []
    for a in range(k * k):
        for b in range(a + 1, k * k):
            d = centres[b] - centres[a]
            if np.isclose(np.hypot(*d), 2.0):
                pairs.append((a, b))
                normals.append(d / 2.0)
                mids.append(0.5 * (centres[a] + centres[b]))
    normals, mids = np.array(normals), np.array(mids)
    tang = np.column_stack([-normals[:, 1], normals[:, 0]])
    ends = np.stack([mids - tang, mids + tang], axis=1)
    pts = np.repeat(mids, 2, axis=0) + np.repeat(tang, 2, axis=0) * np.tile([-0.5, 0.5],
                                                                           len(mids))[:, None]
    lat = Lattice(10.0, 10.0, centres, np.full(k * k, 4.0), np.array(pairs), ends,
                  np.full(len(pairs), 2.0), pts, np.repeat(normals, 2, axis=0),
                  np.ones(2 * len(pairs)))
    kin = build_kinematics(lat)
    rng = np.random.default_rng(0)
    for _ in range(5):
        e = rng.normal(size=(2, 2)) * 1e-3
        eps = 0.5 * (e + e.T)
        q = affine_dofs(lat, eps, rng.normal() * 1e-3, kin.n_bodies)
        eN, eT, _ = kin.strains(q)
        n, t = lat.point_normal, lat.point_tangent
        assert np.allclose(eN, np.einsum("pi,ij,pj->p", n, eps, n), rtol=0, atol=1e-12 * 1e-3)
        assert np.allclose(eT, np.einsum("pi,ij,pj->p", t, eps, n), rtol=0, atol=1e-12 * 1e-3)


def test_affine_field_on_a_tessellated_lattice(small_lattice):
    """General facets: eps_N = n.eps.e, eps_T = t.eps.e with e the unit strut (exact)."""
    lat = small_lattice
    kin = build_kinematics(lat)
    eps = np.array([[1e-3, 4e-4], [4e-4, -2e-3]])
    q = affine_dofs(lat, eps, 3e-3, kin.n_bodies)
    eN, eT, eV = kin.strains(q)
    e = lat.other_centre() - lat.centres[lat.facet_cells[:, 0]]
    e = (e / np.hypot(*e.T)[:, None])[lat.point_facet]
    n, t = lat.point_normal, lat.point_tangent
    inner = lat.point_cells[:, 1] >= 0     # platens are rigid: they cannot follow the field
    assert np.allclose(eN[inner], np.einsum("pi,ij,pj->p", n, eps, e)[inner], rtol=0,
                       atol=1e-15)
    assert np.allclose(eT[inner], np.einsum("pi,ij,pj->p", t, eps, e)[inner], rtol=0,
                       atol=1e-15)


def test_rigid_body_motion_gives_no_strain_and_no_force(small_lattice):
    lat = small_lattice
    model = build_model(lat, P, Loading("compression", "bonded"), elastic=True)
    q = affine_dofs(lat, np.zeros((2, 2)), 2e-3, model.kin.n_bodies)
    q[0::3] += 0.3
    q[1::3] -= 0.1
    eN, eT, eV = model.kin.strains(q)
    assert np.abs(eN).max() < 1e-15 and np.abs(eT).max() < 1e-15 and np.abs(eV).max() < 1e-15
    system = make_system(model)
    f, _ = respond(system, q, tangent="none")
    assert np.abs(f).max() < 1e-9
    system.destroy()


@pytest.mark.parametrize("form,factor", [("paper", 1.0), ("mean_normal", 0.5)])
def test_volumetric_strain_is_the_linearised_area_change(small_lattice, form, factor):
    lat = small_lattice
    kin = build_kinematics(lat, form)
    rng = np.random.default_rng(1)
    q = rng.normal(size=kin.n_dofs) * 1e-8
    _, _, eV = kin.strains(q)
    bodies = np.where(lat.facet_cells == -1, lat.n_cells,
                      np.where(lat.facet_cells == -2, lat.n_cells + 1, lat.facet_cells))
    ref = kin.reference

    def moved(points, body):
        A = rigid_map(ref[body], points)
        return points + np.einsum("pij,pj->pi", A, q[3 * body[:, None] + np.arange(3)])

    ci, cj = lat.centres[lat.facet_cells[:, 0]], lat.other_centre()

    def area(c1, c2, p0, p1):
        def tri(p):
            return 0.5 * np.abs((c2 - c1)[:, 0] * (p - c1)[:, 1] - (c2 - c1)[:, 1] * (p - c1)[:, 0])
        return tri(p0) + tri(p1)

    a0 = area(ci, cj, lat.facet_ends[:, 0], lat.facet_ends[:, 1])
    ends = [0.5 * (moved(lat.facet_ends[:, k], bodies[:, 0]) + moved(lat.facet_ends[:, k],
                                                                      bodies[:, 1]))
            for k in (0, 1)]
    a1 = area(moved(ci, bodies[:, 0]), moved(cj, bodies[:, 1]), *ends)
    exact = factor * (a1 - a0) / a0
    assert np.allclose(eV[0::2], exact, rtol=1e-5, atol=1e-16)


@pytest.mark.parametrize("law", ["elastic", "ldpm"])
def test_tangent_matches_finite_difference_of_internal_force(small_lattice, law):
    lat = small_lattice
    model = build_model(lat, P, Loading("tension", "bonded"), elastic=(law == "elastic"))
    system = make_system(model)
    rng = np.random.default_rng(2)
    q = 0.004 * model.load_direction
    q[system.assembler.free] = rng.normal(size=system.assembler.n_free) * 2e-4
    if law == "ldpm":      # a damaged, committed state to linearise about
        _, res = respond(system, q * 3.0, tangent="none")
        system.state = res.state
    f0, _ = respond(system, q)
    from petsc4py import PETSc

    K = system.assembler.A
    free = system.assembler.free
    dq = rng.normal(size=len(free))
    Kdq = K.createVecLeft()
    K.mult(PETSc.Vec().createWithArray(dq), Kdq)
    h = 1e-9 if law == "ldpm" else 1.0
    qp, qm = q.copy(), q.copy()
    qp[free] += h * dq
    qm[free] -= h * dq
    fd = (respond(system, qp, "none")[0][free] - respond(system, qm, "none")[0][free]) / (2 * h)
    err = np.linalg.norm(Kdq.getArray() - fd) / np.linalg.norm(fd)
    assert err < (1e-12 if law == "elastic" else 1e-5), err
    system.destroy()


def _elastic_system(lattice):
    """A bonded elastic system of ``lattice`` and the elastic material tangents of its
    points (p, 2, 3)."""
    system = make_system(build_model(lattice, P, Loading("compression", "bonded"),
                                     elastic=True))
    D = np.zeros((len(system.assembler.points), 2, 3))
    D[:, 0, 0], D[:, 1, 1] = P.E0, P.alpha * P.E0
    return system, D


def test_the_compiled_tangent_is_the_sum_of_the_element_matrices(small_lattice):
    """The tangent's kernel against K = sum_p w_p B_p^T (D_p[:, :2] B_p + D_p[:, 2] G_p) summed
    densely in numpy, for material tangents with every entry set (unsymmetric, with the
    volumetric column), the prescribed DOFs dropped: to rounding."""
    model = build_model(small_lattice, P, Loading("compression", "frictionless"))
    system = make_system(model)
    asm, kin = system.assembler, model.kin
    rng = np.random.default_rng(5)
    D = rng.normal(size=(kin.n_points, 2, 3)) * P.E0
    asm.tangent(D)
    B, G = kin.B, kin.G[kin.point_facet]
    Ke = kin.weight[:, None, None] * np.transpose(B, (0, 2, 1)) @ (
        D[:, :, :2] @ B + D[:, :, 2:3] * G[:, None, :])
    dofs = kin.dofs
    K = np.zeros((kin.n_dofs, kin.n_dofs))
    np.add.at(K, (dofs[:, :, None], dofs[:, None, :]), Ke)
    K = K[np.ix_(asm.free, asm.free)]
    A = asm.A.convert("dense").getDenseArray()
    assert np.abs(A - K).max() <= 1e-12 * np.abs(K).max()
    assert np.abs(A).max() > 0.1 * np.abs(K).max()
    system.destroy()


def test_a_new_tangent_is_factorised_afresh(small_lattice):
    """On one rank the tangent is written into the matrix's own arrays in place: the next
    solve must factorise the new values (a stale factorisation would give the same x), and
    the matrix must hold the new values (its product with the new solution is the load)."""
    from ldpm_implicit.solvers.static import solve_free

    system, D = _elastic_system(small_lattice)
    asm = system.assembler
    rhs = np.random.default_rng(3).normal(size=asm.n_free)
    asm.tangent(D)
    x1 = solve_free(system, rhs)
    asm.tangent(4.0 * D)
    x4 = solve_free(system, rhs)
    assert np.allclose(x4, x1 / 4.0, rtol=1e-10, atol=0.0)
    # (a stale factorisation fails the solver's backward-error check and is redone with
    # the pivoting package: right x, wrong reason)
    assert system.solver.fallback_note is None
    from petsc4py import PETSc

    Ax = asm.A.createVecLeft()
    asm.A.mult(PETSc.Vec().createWithArray(x4), Ax)
    assert np.allclose(Ax.getArray(), rhs, rtol=1e-9, atol=1e-9 * np.abs(rhs).max())
    system.destroy()


def test_the_solve_check_reads_the_norm_of_the_current_matrix(small_lattice):
    """The backward-error check of every solve, ||b - A x|| / (||A|| ||x|| + ||b||), keeps
    ||A|| per matrix. A solve that cannot be right (preonly with a Jacobi PC) must fail it on
    every matrix: after one 1e12 times stiffer, a stale ||A|| would make the next solve's
    error look 1e12 times smaller and let the wrong answer through."""
    from ldpm_implicit.solvers.linear import LinearSolver, SolverError

    system, D = _elastic_system(small_lattice)
    asm = system.assembler
    solver = LinearSolver(asm.A, {"ksp_type": "preonly", "pc_type": "jacobi"},
                          prefix="stale_norm_test_")
    asm.set_rhs(np.random.default_rng(5).normal(size=asm.n_free))
    for scale in (1e12, 1.0):
        asm.tangent(scale * D)
        with pytest.raises(SolverError, match="backward error"):
            solver.solve(asm.b, asm.x)
    solver.destroy()
    system.destroy()


@pytest.mark.xdist_group("paper_families")   # conftest.py's specimens, made once
@pytest.mark.parametrize("family", PAPER_FAMILIES)
def test_macroscopic_elasticity_against_affine(paper_mesostructures, family, capsys):
    case, meso = paper_mesostructures[family]
    lat = tessellate(case, meso)
    model = build_model(lat, P, Loading("compression", "frictionless"), elastic=True)
    system = make_system(model)
    sol = elastic_solution(system, 0.03)
    app = apparent_elastic(lat, sol["q"], sol["f"], model)
    aff = affine_elastic_constants(lat, P)
    system.destroy()
    with capsys.disabled():
        print(f"\n{family}: E_apparent {app['E_apparent']:.0f} MPa (affine ideal "
              f"{aff['E_affine_ideal']:.0f}, lattice {aff['E_affine_lattice']:.0f}); "
              f"nu_apparent {app['nu_apparent']:.3f} (affine ideal {aff['nu_affine_ideal']:.3f}"
              f", lattice {aff['nu_affine_lattice']:.3f})")
    assert app["E_apparent"] <= aff["E_affine_ideal"]
    assert app["E_apparent"] >= 0.85 * aff["E_affine_ideal"]
    assert app["E_apparent"] <= aff["E_affine_lattice"]     # the Voigt bound of this lattice
    assert np.isclose(app["reaction_top"], -app["reaction_bottom"], rtol=1e-8)


def test_singular_system_is_reported(small_lattice):
    from dataclasses import replace

    model = build_model(small_lattice, P, Loading("compression", "frictionless"), elastic=True)
    no_supports = replace(model, prescribed=np.array([], dtype=int))
    system = make_system(no_supports)
    with pytest.raises(SolverError, match="singular"):
        elastic_solution(system, 0.01)


def test_mpi_two_ranks_match_one(tmp_path):
    import shutil

    from mpi_elastic import compute

    if shutil.which("mpiexec") is None:
        pytest.skip("mpiexec not installed")
    serial = compute()
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    out = tmp_path / "mpi.npz"
    script = Path(__file__).parent / "mpi_elastic.py"
    r = subprocess.run(["mpiexec", "-n", "2", sys.executable, str(script), str(out)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    par = np.load(out)
    assert int(par["size"]) == 2
    for key in ("q_frictionless", "q_bonded", "dq_ldpm"):
        scale = np.abs(serial[key]).max()
        assert np.abs(par[key] - serial[key]).max() <= 1e-10 * max(scale, 1e-30) + 1e-16, key
    assert np.allclose(par["f_ldpm"], serial["f_ldpm"], rtol=1e-12, atol=1e-12)


def test_an_elastic_run_reports_its_moduli_and_writes_its_displacements(tmp_path):
    import meshio
    from support import run_text

    res = run_text("seed = 1\n[specimen]\nwidth = 40.0\nheight = 60.0\n[aggregates]\n"
                   "d_min = 4.0\nd_max = 8.0\nfraction = 0.3\n[material]\nlaw = 'elastic'\n"
                   "[loading]\nkind = 'compression'\ndisplacement = 0.01\n", tmp_path)
    assert res.exit_code == 0
    s = res.summary
    for key in ("E_apparent", "nu_apparent", "n_dofs", "solver"):
        assert key in s
    assert 15000 < s["E_apparent"] < 26000
    mesh = meshio.read(tmp_path / "o" / "displacements.vtu")
    assert {"u", "v", "theta"} <= set(mesh.cell_data)
    assert np.min(np.concatenate(mesh.cell_data["v"])) < -0.005


def test_run_without_loading_section_is_a_clear_error(tmp_path, capsys):
    from ldpm_implicit.cli import main

    case = tmp_path / "c.toml"
    case.write_text("seed = 1\n[specimen]\nwidth = 40.0\nheight = 60.0\n[aggregates]\n"
                    "d_min = 4.0\nd_max = 8.0\nfraction = 0.3\n")
    assert main(["run", str(case), "-o", str(tmp_path / "o"), "-q"]) == 2
    assert "[loading]" in capsys.readouterr().err


def test_facet_state_is_per_rank_points(small_lattice):
    model = build_model(small_lattice, P, Loading("compression", "bonded"))
    system = make_system(model)
    assert len(system.state.eps_N) == len(system.points) == model.kin.n_points
    assert isinstance(system.state, FacetState)
    system.destroy()


def test_iterative_cg_gamg_matches_the_direct_solve(small_lattice):
    """The options-database route: CG + GAMG with the rigid-body near null space."""
    model = build_model(small_lattice, P, Loading("compression", "bonded"), elastic=True)
    direct = make_system(model)
    q_direct = elastic_solution(direct, 0.02)["q"]
    assert direct.solver.description.startswith("lu/")
    direct.destroy()
    iterative = make_system(model, {"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": "1e-12"})
    q_iter = elastic_solution(iterative, 0.02)["q"]
    assert iterative.solver.description == "cg+gamg"
    assert iterative.solver.ksp.getIterationNumber() > 0
    assert np.abs(q_iter - q_direct).max() <= 1e-7 * np.abs(q_direct).max()
    assert len(iterative.assembler.A.getNearNullSpace().getVecs()) == 3   # rigid modes
    iterative.destroy()
