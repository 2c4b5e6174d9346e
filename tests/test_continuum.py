"""The elastic continuum around a zone of particles (continuum/, [model] adaptive): its
assembly and condensation, the coupling with the lattice (issue 32's item 2), the a-priori
zone and its aggregates."""

from __future__ import annotations

import numpy as np
import pytest

from ldpm_implicit import Case
from ldpm_implicit.continuum.elastic import (
    ElasticConstants,
    condense,
    stiffness,
    triangle_areas,
)
from ldpm_implicit.continuum.presolve import notched_beam_mesh
from ldpm_implicit.continuum.region import surround
from ldpm_implicit.continuum.zone import (
    cut_mesostructure,
    lattice_constants,
    zone_case,
    zone_lattice,
)
from ldpm_implicit.errors import CaseError
from ldpm_implicit.geometry import generate_mesostructure
from ldpm_implicit.mechanics.cell_stress import cell_stresses
from ldpm_implicit.mechanics.loading import Loading
from ldpm_implicit.mechanics.model import build_model
from ldpm_implicit.pipeline import tessellate
from ldpm_implicit.scenes import scene_for
from ldpm_implicit.scenes.bending import mouth_gauge
from ldpm_implicit.solvers.static import apparent_elastic, elastic_solution, make_system
from ldpm_implicit.tessellation import tessellate as tessellate_raw

AGG_SMALL = {"d_min": 2.0, "d_max": 4.0, "fraction": 0.36, "enlargement": {"absolute": 0.5}}
AGG_BEAM = {"d_min": 4.0, "d_max": 10.0, "fraction": 0.36, "grading": "fuller",
            "enlargement": {"absolute": 1.0}}


def _solve(lattice, material, loading, magnitude, scene=None):
    model = (scene.model(lattice, material, loading, elastic=True) if scene is not None
             else build_model(lattice, material.params, loading, elastic=True))
    system = make_system(model)
    try:
        sol = elastic_solution(system, magnitude)
        f_lattice = system.assembler.internal_force(sol["response"].sigma_N,
                                                    sol["response"].sigma_T)
    finally:
        system.destroy()
    return model, sol, f_lattice


def test_condensation_is_the_full_solve():
    """K_c q = the force of the whole continuum at its tied nodes when its other nodes are
    in balance, and q^T K_c q / 2 its energy: checked on a beam mesh with its left and right
    columns tied to three fictitious bodies' (u, v) (a random q)."""
    from ldpm_implicit.continuum.elastic import Tie

    mesh = notched_beam_mesh(60.0, 20.0, 4.0)
    x = mesh.points[:, 0]
    ends = np.flatnonzero((x == 0) | (x == 60.0))
    ties = [Tie(2 * int(k) + a, (3 * (int(k) % 3) + a, 3 * (int(k) % 3) + 2),
                (1.0, 0.1 * (k % 5))) for k in ends for a in (0, 1)]
    const = ElasticConstants(30000.0, 0.2)
    Kc, side = condense(mesh, const, ties, 9)
    q = np.random.default_rng(0).normal(size=9)
    u = side.displacements(q).ravel()
    K = stiffness(mesh, const)
    f = K @ u
    tied = np.array([t.dof for t in ties])
    own = np.setdiff1d(np.arange(len(u)), tied)
    assert np.max(np.abs(f[own])) < 1e-9 * np.max(np.abs(f))      # the rest in balance
    assert 0.5 * q @ (Kc @ q) == pytest.approx(0.5 * u @ f, rel=1e-10)


def test_plane_strain_of_the_measured_constants_is_the_same_stiffness():
    """[model] continuum = "plane_strain" reports the 3D constants whose plane-strain
    stiffness is the plane-stress stiffness of the lattice's measured ones."""
    mesh = notched_beam_mesh(40.0, 10.0, 2.0)
    E, nu = 24000.0, 0.26
    nu3 = nu / (1 + nu)
    a = stiffness(mesh, ElasticConstants(E, nu))
    b = stiffness(mesh, ElasticConstants(E * (1 - nu3**2), nu3, "strain"))
    assert abs(a - b).max() < 1e-10 * abs(a).max()


@pytest.fixture(scope="module")
def half_and_half():
    """A 60 x 120 mm lattice (2-4 mm aggregates) and the same lattice with a 60 mm
    continuum on its right, both between frictionless platens, elastic."""
    out = []
    for seed in (3, 4):
        case = Case.from_dict({"seed": seed, "specimen": {"width": 60.0, "height": 120.0},
                               "aggregates": AGG_SMALL})
        lat = tessellate_raw(case, generate_mesostructure(case)[0])
        const = lattice_constants(lat, case.material)
        loading = Loading("compression", "frictionless")
        solo = _solve(lat, case.material, loading, 0.01)
        coupled_lat = surround(lat, 120.0, 0.0, const, platens=(True, True))
        coupled = _solve(coupled_lat, case.material, loading, 0.01)
        out.append((lat, const, solo, coupled_lat, coupled))
    return out


def test_half_lattice_half_continuum_carries_one_stress(half_and_half):
    """Under a uniaxial strain the continuum half's mean stress is E eps (its constants are
    the lattice's), the lattice half's differs from it by less than the lattice's own
    scatter (the std of its 6 mm strips' mean stress, alone), and the whole carries E eps
    x its width to 0.5 %."""
    for lat, const, solo, cz, coupled in half_and_half:
        model, sol, f_lat = coupled
        eps = 0.01 / 120.0
        region = cz.continuum
        sigma = np.concatenate(region.stresses(sol["q"]))
        areas = np.concatenate([triangle_areas(s.mesh) for s in region.sides])
        s_cont = -np.average(sigma[:, 1], weights=areas)
        top = model.top_v_dof
        chain_top = region.sides[0].mesh.points[-1, 0]     # the continuum's top row starts
        s_lat = -f_lat[top] / chain_top
        scatter = _strip_scatter(lat, solo[1])
        assert s_cont == pytest.approx(const.E * eps, rel=5e-3)
        assert abs(s_lat - s_cont) < scatter
        assert -sol["f"][top] / 120.0 == pytest.approx(const.E * eps, rel=5e-3)


def _strip_scatter(lat, sol) -> float:
    """The std of the mean stress sigma_yy (cells, Love-Weber) of 6 mm strips of ``lat``."""
    cs = cell_stresses(lat, sol["response"].sigma_N, sol["response"].sigma_T)
    x = lat.centres[:, 0]
    means = [-np.average(cs[k, 1], weights=lat.cell_area[k])
             for a in np.arange(0.0, lat.width, 6.0) if np.any(k := (x >= a) & (x < a + 6.0))]
    return float(np.std(means))


def test_interface_makes_no_stress_concentration(half_and_half):
    """The cells' stress along the interface (the last 12 mm of the lattice) changes with
    the coupling by less than the lattice's own strip-to-strip scatter, and the continuum's
    elements next to it carry its mean stress within that scatter too."""
    for lat, _const, solo, cz, coupled in half_and_half:
        scatter = _strip_scatter(lat, solo[1])
        n = lat.n_cells
        x = lat.centres[:, 0]
        cs0 = cell_stresses(lat, solo[1]["response"].sigma_N, solo[1]["response"].sigma_T)
        r = coupled[1]["response"]
        cs1 = cell_stresses(cz, r.sigma_N, r.sigma_T)[:n]
        near = (x > lat.width - 12.0) & (x < lat.width - 6.0)     # (the chain: trimmed)
        change = (np.average(cs1[near, 1], weights=lat.cell_area[near])
                  - np.average(cs0[near, 1], weights=lat.cell_area[near]))
        assert abs(change) < scatter
        side = cz.continuum.sides[0]
        sigma = cz.continuum.stresses(coupled[1]["q"])[0]
        c = side.mesh.points[side.mesh.triangles].mean(axis=1)
        first = c[:, 0] < lat.width + 6.0
        a = triangle_areas(side.mesh)
        mean_all = np.average(sigma[:, 1], weights=a)
        assert abs(np.average(sigma[first, 1], weights=a[first]) - mean_all) < scatter


def _beam_case(seed: int, threshold: float, depth: float = 93.0, **model) -> Case:
    return Case.from_dict({
        "seed": seed, "specimen": {"width": 2.4 * depth, "height": depth},
        "aggregates": AGG_BEAM, "material": {"law": "elastic"},
        "model": {"threshold": threshold, **model},
        "loading": {"kind": "three_point_bending", "span": 2.176 * depth,
                    "bearing_width": 0.1 * depth, "displacement": 0.01},
        "notch": {"depth": 0.3 * depth}})


def _beam_stiffness(case: Case, lattice) -> tuple[float, float]:
    """(P / deflection, P / CMOD) of the elastic beam (N/mm per mm)."""
    scene = scene_for("three_point_bending")
    model, sol, _ = _solve(lattice, case.material, case.loading, 0.01, scene)
    k = apparent_elastic(lattice, sol["q"], sol["f"], model)["stiffness"]
    cmod = mouth_gauge(lattice, case.loading, case.aggregates.d_max) @ sol["q"]
    return k, k * 0.01 / cmod


def test_coupled_elastic_beam_has_the_full_lattices_stiffness():
    """A D = 93 mm notched beam, particles in the zone of threshold 0.5 (36 % of its length)
    cut from the whole beam's aggregates, against the full lattice, three seeds: P/CMOD
    (the crack mouth's compliance, the fracture test's measure) to 1 % on the mean and 2 %
    each (measured +0.2 ... +1.4 %, mean +0.8 %); P/deflection within 4 % each, 2.5 % on the
    mean (measured -2.1 ... -0.6 %: the load point's deflection also has the bearings' local
    indentation, which the continuum's bearing bodies reproduce only roughly)."""
    ratios = []
    for seed in (1, 2, 3):
        case = _beam_case(seed, 0.5)
        meso, _ = generate_mesostructure(case)
        full = _beam_stiffness(case, tessellate(case, meso))
        lattice, _, zone, summary = zone_lattice(case, meso)
        assert 0.3 < summary["share_of_specimen"] < 0.45
        ratios.append(np.array(_beam_stiffness(case, lattice)) / np.array(full))
    ratios = np.array(ratios)
    assert np.all(np.abs(ratios[:, 1] - 1) < 0.02)
    assert abs(ratios[:, 1].mean() - 1) < 0.01
    assert np.all(np.abs(ratios[:, 0] - 1) < 0.04)
    assert abs(ratios[:, 0].mean() - 1) < 0.025


def test_zone_generated_alone_has_the_whole_specimens_statistics():
    """The aggregates a zone generates alone (zone_aggregates = "own") against those of the
    whole beam inside the zone, away from its cut faces by d_max (where the wall effect of
    the zone's own faces lies), over three seeds: area fraction and mean size within 10 %
    (one zone's aggregates are ~100 particles: their fraction scatters by ~5 %)."""
    own, whole = [], []
    for seed in (1, 2, 3):
        case = _beam_case(seed, 0.5)
        zone = scene_for("three_point_bending").zone(case.loading, case.specimen, 10.0, 0.5)
        alone = generate_mesostructure(zone_case(case, zone))[0]
        cut = cut_mesostructure(generate_mesostructure(case)[0], zone.x0 - 20.0,
                                zone.x1 + 20.0)
        for meso, store, shift in ((alone, own, 0.0), (cut, whole, 20.0)):
            x = meso.x - shift
            inside = (x > 10.0) & (x < zone.width - 10.0)
            area = (zone.width - 20.0) * case.specimen.height
            store.append((meso.areas[inside].sum() / area,
                          np.mean(np.sqrt(meso.a[inside] * meso.b[inside]))))
    own, whole = np.mean(own, axis=0), np.mean(whole, axis=0)
    assert own[0] == pytest.approx(whole[0], rel=0.1)
    assert own[1] == pytest.approx(whole[1], rel=0.1)


def test_adaptive_beam_peak_is_the_full_lattices():
    """The D = 93 mm beam (the validation's calibrated facets) loaded to 5 % of its peak
    with particles in the zone of threshold 0.7 (31 % of its length, the whole beam's
    aggregates in it), against the full lattice: the peak within 3 % (measured +1.3 % on
    this seed; -0.9 ... +1.3 % over three, benchmarks/bench_adaptive.py) and the run in
    balance."""
    from ldpm_implicit import api

    spec = {"seed": 2, "specimen": {"width": 223.2, "height": 93.0},
            "aggregates": AGG_BEAM, "material": {"sigma_t": 4.34, "l_t": 263.9},
            "loading": {"kind": "three_point_bending", "span": 202.368,
                        "bearing_width": 9.3}, "notch": {"depth": 27.9}}
    full = api.run(Case.from_dict(spec)).summary
    adaptive = api.run(Case.from_dict({**spec, "model": {
        "adaptive": True, "threshold": 0.7, "zone_aggregates": "whole"}})).summary
    assert full["status"] == adaptive["status"] == "finished"
    assert adaptive["peak_load"] == pytest.approx(full["peak_load"], rel=0.03)
    assert adaptive["zone"]["n_cells"] < 0.4 * full["tessellation"]["n_cells"]
    assert abs(adaptive["energy_residual"]) < 1e-3


def test_adaptive_false_is_todays_model():
    """[model] adaptive = false is the case without [model]: the same inputs' hashes (so
    every cached output and every number stays)."""
    base = {"seed": 1, "specimen": {"width": 40.0, "height": 80.0}, "aggregates": AGG_SMALL,
            "loading": {"kind": "compression"}}
    a = Case.from_dict(base)
    b = Case.from_dict({**base, "model": {"adaptive": False, "threshold": 0.3}})
    assert all(a.inputs_hash(s) == b.inputs_hash(s) for s in ("particles", "lattice", "run"))


@pytest.mark.parametrize("model, message", [
    ({"adaptive": True}, "this scene has no zone"),
    ({"threshold": 1.5}, "[model] threshold = 1.5: must be in (0.0, 1.0]"),
    ({"continuum": "shell"}, "[model] continuum = 'shell': must be one of"),
    ({"zones": 2}, "[model] zones: unknown key"),
])
def test_model_table_errors(model, message):
    with pytest.raises(CaseError) as err:
        Case.from_dict({"seed": 1, "specimen": {"width": 40.0, "height": 80.0},
                        "aggregates": AGG_SMALL, "loading": {"kind": "compression"},
                        "model": model})
    assert message in str(err.value)


def test_zone_cut_from_the_whole_has_the_whole_lattices_cells():
    """zone_aggregates = "whole": away from the zone's cut faces (by 2 d_max) its cells are
    the full lattice's (the zone's x0 on the grid: continuum.zone.on_grid), so that a paired
    comparison measures the continuum and not another tessellation."""
    case = _beam_case(1, 0.5)
    meso, _ = generate_mesostructure(case)
    full = tessellate_raw(case, meso)
    lattice, zmeso, zone, _ = zone_lattice(case, meso)
    assert zone.x0 / case.spacing() == pytest.approx(round(zone.x0 / case.spacing()), abs=1e-9)
    inner = np.flatnonzero((zmeso.x > 20.0) & (zmeso.x < zone.width - 20.0))
    assert inner.size > 20
    where = {(round(x, 9), round(y, 9)): k for k, (x, y) in enumerate(zip(meso.x, meso.y))}
    match = [where[(round(zmeso.x[k] + zone.x0, 9), round(zmeso.y[k], 9))] for k in inner]
    rel = np.abs(lattice.cell_area[inner] / full.cell_area[match] - 1)
    # measured: 40 of 46 equal to the bit, the others a grid triangle apart (0.27 % at most:
    # grid points equidistant from two particles, resolved apart by the shift's rounding);
    # off the grid by a fraction of its spacing, every cell's outline moves
    assert np.mean(rel < 1e-12) > 0.8
    assert rel.max() < 0.01


def test_averaging_keeps_a_uniform_field():
    """The continuum's stress measure averages: a uniform field stays as it is, a spike on
    one element is spread over the elements within the radius."""
    from ldpm_implicit.continuum.elastic import averaging_matrix

    mesh = notched_beam_mesh(60.0, 20.0, 2.0)
    A = averaging_matrix(mesh, 5.0)
    assert np.allclose(A @ np.full(A.shape[0], 3.0), 3.0)
    spike = np.zeros(A.shape[0])
    spike[len(spike) // 2] = 1.0
    assert 0 < (A @ spike).max() < 0.2


def test_coupled_model_on_two_mpi_ranks_is_the_serial_one(tmp_path):
    """The continuum's matrix joins the pattern on every rank and its values on rank 0
    only (mechanics/assembly.py): an elastic adaptive beam on two ranks has the serial
    stiffness to 1e-10 (a nonlinear D = 93 mm run measured the same: peak and work to 1e-13)."""
    import json
    import os
    import shutil
    import subprocess
    import sys

    from ldpm_implicit import api

    if shutil.which("mpiexec") is None:
        pytest.skip("mpiexec not installed")
    text = ("seed = 1\n[specimen]\nwidth = 223.2\nheight = 93.0\n[aggregates]\n"
            "d_min = 4.0\nd_max = 10.0\nfraction = 0.36\n[material]\nlaw = 'elastic'\n"
            "[loading]\nkind = 'three_point_bending'\nspan = 202.4\nbearing_width = 9.3\n"
            "displacement = 0.01\n[notch]\ndepth = 27.9\n[model]\nadaptive = true\n")
    path = tmp_path / "beam.toml"
    path.write_text(text)
    serial = api.run(Case.load(path), tmp_path / "serial").summary
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", MPLBACKEND="Agg")
    r = subprocess.run(["mpiexec", "-n", "2", sys.executable, "-m", "ldpm_implicit.cli", "run",
                        str(path), "-o", str(tmp_path / "mpi"), "-q"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    par = json.loads((tmp_path / "mpi" / "summary.json").read_text())
    assert serial["zone"]["share_of_specimen"] < 0.5
    for key in ("n_cells", "continuum_elements", "x0_mm"):
        assert par["zone"][key] == serial["zone"][key]
    assert np.isfinite(serial["E_affine_lattice"])
    assert par["stiffness"] == pytest.approx(serial["stiffness"], rel=1e-10)


def test_implex_on_a_coupled_beam_closes_its_energy():
    """IMPL-EX (under the CMOD) on the D = 93 mm beam with particles in the zone: its peak
    the full lattice's within 1 % (measured -0.2 %), and the energy closed within 0.5 %
    across both regions (the continuum's work in the marked steps' path-integrated account
    too: without it, +4.3 %)."""
    from ldpm_implicit import api

    spec = {"seed": 1, "specimen": {"width": 223.2, "height": 93.0}, "aggregates": AGG_BEAM,
            "loading": {"kind": "three_point_bending", "span": 202.4, "bearing_width": 9.3},
            "notch": {"depth": 27.9}, "solver": {"scheme": "implex", "control": "cmod"}}
    full = api.run(Case.from_dict(spec)).summary
    coupled = api.run(Case.from_dict({**spec, "model": {
        "adaptive": True, "zone_aggregates": "whole", "grow": False}})).summary
    assert coupled["peak_load"] == pytest.approx(full["peak_load"], rel=0.01)
    assert abs(coupled["energy_residual"]) < 0.005


def test_a_zone_over_the_whole_beam_is_the_full_lattice():
    """threshold -> 0: the zone is the whole beam, with no continuum, and the coupled path
    gives the full lattice's elastic stiffness to the bit's rounding (measured: equal to
    1e-15), through the same zone code (grid, cut, trim, bearings: none to add)."""
    case = _beam_case(1, 0.01)
    meso, _ = generate_mesostructure(case)
    full = _beam_stiffness(case, tessellate(case, meso))
    lattice, _, zone, summary = zone_lattice(case, meso)
    assert summary["share_of_specimen"] == 1.0 and summary["continuum_elements"] == 0
    assert np.allclose(_beam_stiffness(case, lattice), full, rtol=1e-12)
