"""The scenes past the paper's: a (notched) beam in three-point bending and platens with
Coulomb friction, each checked by a number that fails when the scene is wrong."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support import follow, run_text

from ldpm_implicit import pipeline
from ldpm_implicit.config import parse_case
from ldpm_implicit.errors import CaseError
from ldpm_implicit.geometry import generate_mesostructure
from ldpm_implicit.scenes import scene_for
from ldpm_implicit.solvers.static import apparent_elastic, elastic_solution, make_system
from ldpm_implicit.tessellation.lattice import BOTTOM, TOP

FINE = {"d_min": 2.0, "d_max": 4.0, "fraction": 0.36, "enlargement": {"absolute": 0.5}}


def beam_case(depth=40.0, span_ratio=4.0, notch=0.0, law="ldpm", seed=1, aggregates=FINE):
    span = span_ratio * depth
    data = {"seed": seed, "specimen": {"width": span + 0.6 * depth, "height": depth},
            "aggregates": aggregates, "material": {"law": law},
            "loading": {"kind": "three_point_bending", "span": span,
                        "bearing_width": 0.1 * depth, "displacement": 0.01}}
    if notch:
        data["notch"] = {"depth": notch * depth}
    return parse_case(data)


def elastic_of(case):
    """(lattice, model, elastic solution) of a case's scene for its displacement."""
    lattice = pipeline.tessellate(case, generate_mesostructure(case)[0])
    model = scene_for(case.loading.kind).model(lattice, case.material, case.loading,
                                              elastic=True)
    system = make_system(model)
    try:
        return lattice, model, elastic_solution(system, case.loading.displacement)
    finally:
        system.destroy()


def test_beam_bearings_only_under_their_strips():
    case = beam_case()
    lattice = pipeline.tessellate(case, generate_mesostructure(case)[0])
    j = lattice.facet_cells[:, 1]
    x = lattice.facet_ends[..., 0]
    for side, strips in ((BOTTOM, case.loading.supports(lattice.width)),
                         (TOP, case.loading.load_plate(lattice.width))):
        on = j == side
        inside = np.zeros(on.sum(), bool)
        for lo, hi in strips:
            inside |= (x[on].min(1) >= lo - 1e-9) & (x[on].max(1) <= hi + 1e-9)
        assert inside.all()
        # the strips are covered: the facets' lengths add up to the bearings' widths
        length = np.hypot(*(lattice.facet_ends[on, 1] - lattice.facet_ends[on, 0]).T).sum()
        assert length == pytest.approx(len(strips) * case.loading.bearing_width, rel=1e-9)


def test_beam_elastic_stiffness_against_timoshenko():
    """An unnotched beam (S = 4 D) at the load plate: Timoshenko's deflection P S^3 / 48 E I
    + P S / 4 kappa G A with the lattice's own E and nu (an elastic compression of a block of
    the same material), less the bearings' indentation. Measured 0.943-0.972 of the theory
    on seeds 1-3: a beam bedded on its whole bottom face, or supports that held its shear,
    would be several times stiffer."""
    case = beam_case(law="elastic")
    lattice, model, sol = elastic_of(case)
    P = abs(sol["f"][model.top_v_dof])
    block = parse_case({"seed": 1, "specimen": {"width": 160.0, "height": 80.0},
                        "aggregates": FINE, "material": {"law": "elastic"},
                        "loading": {"kind": "compression", "displacement": 0.01}})
    lat2, model2, sol2 = elastic_of(block)
    app = apparent_elastic(lat2, sol2["q"], sol2["f"], model2)
    E, nu = app["E_apparent"], app["nu_apparent"]
    D, S = lattice.height, case.loading.span
    theory = S**3 / (48 * E * D**3 / 12) + S / (4 * (5 / 6) * E / (2 * (1 + nu)) * D)
    ratio = (P / 0.01) * theory
    assert 0.90 < ratio < 1.0, ratio


def test_notched_beam_cmod_run_passes_the_peak(tmp_path):
    """A notched beam (D = 40 mm, a0 = 0.3 D) under CMOD control: complete to 5 % of the
    peak, every step in balance, the energy closed; the CMOD grows every step
    (the control) and the load-point deflection need not; the work of fracture is the load's
    work over the ligament, within the facets' fracture energy per unit ligament
    G_t = l_t sigma_t^2 / 2 E0 and a few times it (cracks branch and cross the facets at an
    angle)."""
    text = f"""seed = 2
[specimen]
width = 120.0
height = 40.0
[aggregates]
d_min = {FINE['d_min']}
d_max = {FINE['d_max']}
fraction = 0.36
[aggregates.enlargement]
absolute = 0.5
[loading]
kind = "three_point_bending"
span = 100.0
bearing_width = 5.0
[notch]
depth = 12.0
[solver]
control = "cmod"
stop_post_peak = 0.05
[solver.newton]
max_growth = 3.0
"""
    res = run_text(text, tmp_path)
    s = res.summary
    assert s["complete"] and s["control"] == "cmod"
    assert s["max_out_of_balance"] < 0.01 and abs(s["energy_residual"]) < 0.01
    assert s["work_of_fracture_stop_load_fraction"] <= 0.05
    cmod = res.curve["cmod"]
    assert np.all(np.diff(cmod) > 0)
    g_t = 50.0 * 3.7**2 / (2 * 32081.0)
    assert g_t < s["work_of_fracture"] < 4 * g_t
    assert s["nominal_strength"] == pytest.approx(
        3 * s["peak_load"] * 100.0 / (2 * 40.0**2))
    # the crack runs up from the notch: the facets that opened most lie in the ligament
    cracks = np.load(tmp_path / "o" / "cracks.npz")
    mid = cracks["segments"].mean(axis=1)
    widest = np.argsort(cracks["end"])[-10:]
    assert np.all(np.abs(mid[widest, 0] - 60.0) < 15.0)
    assert json.loads((tmp_path / "o" / "curve.json").read_text())["columns"]["cmod"]


@pytest.mark.parametrize("change, message", [
    ({"loading.span": 200.0}, "span + bearing_width"),
    ({"notch.depth": 39.0}, "below 0.9 x the depth"),
    ({"notch.size": 3.0}, "[notch] size: unknown key"),
    ({"solver.control": "cmod", "loading.kind": "compression"}, "crack mouth"),
])
def test_beam_errors_name_the_field(change, message):
    data = {"seed": 1, "specimen": {"width": 120.0, "height": 40.0}, "aggregates": FINE,
            "loading": {"kind": "three_point_bending", "span": 100.0,
                        "bearing_width": 5.0}, "notch": {"depth": 12.0}}
    if change.get("loading.kind") == "compression":
        data["loading"] = {"kind": "compression"}
        data.pop("notch")
    from ldpm_implicit.config import apply_overrides
    data = apply_overrides(data, {k: v for k, v in change.items() if k != "loading.kind"})
    with pytest.raises(CaseError, match=message.replace("[", r"\[").replace("]", r"\]")
                       .replace("+", r"\+")):
        parse_case(data)


def test_friction_platen_shear_bounded_by_coulomb():
    """Compression between platens with mu = 0.1: at every step each platen cell's shear
    force stays within mu x its normal force (summed over its contact points), some of them
    slide (at the bound), and the energy closes with the slip's work booked."""
    mu = 0.1
    case = parse_case({"seed": 3, "specimen": {"width": 30.0, "height": 60.0},
                       "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
                       "loading": {"kind": "compression", "platens": "friction",
                                   "friction": mu}})
    from ldpm_implicit.tessellation import tessellate
    lattice = tessellate(case, generate_mesostructure(case)[0])
    problem = pipeline.path_problem(case, lattice)
    model = problem.system.model
    pts = problem.system.points
    plat = model.platen_point[pts]
    cell = lattice.point_cells[pts][plat, 0]
    w = model.kin.weight[pts][plat]
    worst, sliding = [], []

    def on_step(rec, q, state):
        N = np.bincount(cell, w * state.sigma_N[plat], lattice.n_cells)
        T = np.bincount(cell, w * state.sigma_T[plat], lattice.n_cells)
        has = np.bincount(cell, minlength=lattice.n_cells) > 0
        worst.append(np.max(np.abs(T[has]) - mu * np.maximum(-N[has], 0.0)) / np.abs(N).max())
        ratio = np.abs(state.sigma_T[plat]) / np.maximum(-mu * state.sigma_N[plat], 1e-30)
        sliding.append(np.mean(ratio > 1 - 1e-9))

    res = follow(problem, "implex", on_step=on_step, control="indirect", max_steps=40)
    assert len(res.records) == 40
    assert max(worst) <= 1e-9
    assert max(sliding) > 0.1         # measured: 0.19 of the points
    last = res.records[-1]
    residual = (last.external_work - last.elastic_energy - last.dissipated
                - last.jump_work - last.viscous - last.kinetic) / last.external_work
    assert abs(residual) < 0.01


def disk_case(seed=1, law="elastic", diameter=60.0, strip=4.0):
    return parse_case({"seed": seed, "specimen": {"shape": "disk", "diameter": diameter},
                       "aggregates": FINE, "material": {"law": law},
                       "loading": {"kind": "splitting", "strip_width": strip,
                                   "displacement": 0.01}})


def test_disk_generation_and_cells_keep_to_the_circle():
    """Every enlarged particle lies in the disk, the fraction is reached on the disk's area,
    the cells tile it exactly, and the bearing facets lie under the two strips only."""
    case = disk_case()
    meso = generate_mesostructure(case)[0]
    r = 30.0
    reach = np.hypot(meso.x - r, meso.y - r) + np.maximum(meso.a_enl, meso.b_enl)
    assert reach.max() <= r + 1e-9
    assert meso.fraction == pytest.approx(0.36, abs=0.005)
    lattice = pipeline.tessellate(case, meso)
    assert lattice.cell_area.sum() == pytest.approx(np.pi * r**2, rel=1e-12)
    inner = lattice.facet_cells[:, 1] >= 0
    assert np.all(np.hypot(*(lattice.facet_ends[inner] - r).reshape(-1, 2).T) <= r + 0.5)
    plat = ~inner
    assert 2 <= plat.sum() <= 12
    assert np.all(np.abs(lattice.facet_ends[plat][..., 0] - r) <= 2.0 + 1e-9)
    assert set(lattice.facet_cells[plat, 1]) == {BOTTOM, TOP}


def test_disk_elastic_diametral_opening_against_the_closed_form():
    """Under two diametral loads P the horizontal diameter of an elastic disk (plane
    stress) opens by (P / E)(4 / pi - 1 + nu), the integral of the Hertz stresses along it;
    with the lattice's own E and nu (an elastic compression of a block) the scene's gauge
    gives 0.99-1.04 of it on seeds 1-3 (strips of b/D = 0.07)."""
    from ldpm_implicit.scenes.splitting import diameter_gauge

    case = disk_case()
    lattice, model, sol = elastic_of(case)
    P = abs(sol["f"][model.top_v_dof])
    opening = diameter_gauge(lattice, case.aggregates.d_max) @ sol["q"]
    block = parse_case({"seed": 1, "specimen": {"width": 120.0, "height": 60.0},
                        "aggregates": FINE, "material": {"law": "elastic"},
                        "loading": {"kind": "compression", "displacement": 0.01}})
    lat2, model2, sol2 = elastic_of(block)
    app = apparent_elastic(lat2, sol2["q"], sol2["f"], model2)
    theory = P / app["E_apparent"] * (4 / np.pi - 1 + app["nu_apparent"])
    assert opening / theory == pytest.approx(1.0, abs=0.06)


def test_split_disk_runs_past_its_peak(tmp_path):
    """The default (IMPL-EX, indirect) splits a small disk: complete, in balance, and its
    f_st = 2 P / (pi D) between 0.4 and 1.2 x the facets' sigma_t (a splitting crack runs
    along the loaded diameter)."""
    text = """seed = 1
[specimen]
shape = "disk"
diameter = 60.0
[aggregates]
d_min = 2.0
d_max = 4.0
fraction = 0.36
[aggregates.enlargement]
absolute = 0.5
[loading]
kind = "splitting"
strip_width = 4.0
"""
    s = run_text(text, tmp_path).summary
    assert s["complete"] and s["max_out_of_balance"] < 0.01
    assert abs(s["energy_residual"]) < 0.01
    assert s["splitting_strength"] == pytest.approx(2 * s["peak_load"] / (np.pi * 60.0))
    assert 0.4 * 3.7 < s["splitting_strength"] < 1.2 * 3.7
    cracks = np.load(tmp_path / "o" / "cracks.npz")
    mid = cracks["segments"].mean(axis=1)
    widest = np.argsort(cracks["end"])[-8:]
    assert np.all(np.abs(mid[widest, 0] - 30.0) < 12.0)


@pytest.mark.parametrize("specimen, loading, message", [
    ({"shape": "disk", "diameter": 60.0}, {"kind": "compression"}, "a disk specimen cannot"),
    ({"width": 60.0, "height": 60.0}, {"kind": "splitting", "strip_width": 4.0},
     "a rectangle specimen cannot"),
    ({"shape": "disk", "diameter": 60.0, "width": 60.0},
     {"kind": "splitting", "strip_width": 4.0}, "a disk has a diameter"),
    ({"shape": "disk", "diameter": 60.0}, {"kind": "splitting", "strip_width": 40.0},
     "at most half the diameter"),
])
def test_disk_errors_name_the_field(specimen, loading, message):
    with pytest.raises(CaseError, match=message):
        parse_case({"seed": 1, "specimen": specimen, "aggregates": FINE, "loading": loading})
