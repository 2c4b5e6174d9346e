"""The LDPM facet law (paper section 6, eq 17-42): closed-form checks on single facets."""

import numpy as np
import pytest
from facet_helpers import random_states, run_path, trapezoid

from ldpm_implicit.cli import main
from ldpm_implicit.mechanics.facet_law import (
    FacetState,
    TensionConstants,
    compressive_boundary,
    facet_response,
    shear_boundary,
    sigma_0,
    tension_constants,
)
from ldpm_implicit.mechanics.params import FacetParams

P = FacetParams()


def effective(sN, sT, p=P):
    return np.sqrt(sN**2 + sT**2 / p.alpha)


@pytest.mark.parametrize("length", [2.0, 5.0, 10.0, 30.0])
def test_pure_tension_peak_and_fracture_energy(length):
    eps0 = P.sigma_t / P.E0
    H_t = 2 * P.E0 / (P.l_t / length - 1)
    # fine on the elastic part and on the tail (to e^-30), where sigma is exactly on (27)
    decay = P.sigma_t / H_t
    eps = np.concatenate([np.linspace(0.0, eps0, 200), eps0 + decay * np.linspace(0, 30, 3001)[1:]])
    sN, sT = run_path(P, length, eps)
    k = np.argmax(sN)
    assert abs(sN[k] - P.sigma_t) < 1e-3 * P.sigma_t
    assert abs(eps[k] - eps0) <= 1e-12
    assert np.all(sT == 0)
    dissipated = trapezoid(sN, eps) * length      # N/mm per unit facet area
    assert abs(dissipated / P.G_t - 1) < 0.01


@pytest.mark.parametrize("length", [50.0, 80.0])
def test_long_strut_is_capped_keeping_fracture_energy(length):
    """l >= l_t would snap back: sigma_t is lowered so that l_t,eff = l/0.99, G_t kept."""
    c = tension_constants(P, np.array([length]))
    assert c.H_t[0] > 0
    assert np.isclose(c.H_t[0], 198 * P.E0)
    s_cap = P.sigma_t * np.sqrt(0.99 * P.l_t / length)
    e0 = s_cap / P.E0
    eps = np.concatenate([np.linspace(0.0, e0, 200),
                          e0 + s_cap / c.H_t[0] * np.linspace(0, 30, 3001)[1:]])
    sN, _ = run_path(P, length, eps)
    assert abs(sN.max() / s_cap - 1) < 2e-3
    assert abs(trapezoid(sN, eps) * length / P.G_t - 1) < 0.01


def test_pure_shear_peak_is_sigma_s():
    eps = np.linspace(0.0, 3e-3, 3001)
    _, sT = run_path(P, 5.0, np.zeros_like(eps), eps)
    assert abs(sT.max() - P.sigma_s) < 1e-9
    # shear with a tiny opening goes through the tensile branch (omega -> 0): same peak
    _, sT = run_path(P, 5.0, np.full_like(eps, 1e-12), eps)
    assert abs(sT.max() / P.sigma_s - 1) < 1e-3


@pytest.mark.parametrize("omega", [0.2, 0.5, 0.8, 1.2, 1.5])
def test_mixed_path_peak_lies_on_sigma_0(omega):
    """Proportional path at fixed coupling angle: the effective stress peaks at sigma_0(w)."""
    t = np.linspace(0.0, 1.0, 4001)
    s0, _ = sigma_0(P, P.sigma_t, omega)
    eps_peak = s0 / P.E0
    e = 2.0 * eps_peak * t
    eN = e * np.sin(omega)
    eT = e * np.cos(omega) / np.sqrt(P.alpha)
    sN, sT = run_path(P, 5.0, eN, eT)
    peak = effective(sN, sT).max()
    assert abs(peak / s0 - 1) < 1e-3
    assert np.allclose(np.arctan2(sN[1:], np.sqrt(P.alpha) * sT[1:] / P.alpha), omega)


def test_sigma_0_limits_and_eq29_form():
    omega = np.linspace(0.05, np.pi / 2 - 0.05, 50)
    s, c = np.sin(omega), np.cos(omega)
    k = 2 * P.alpha * c**2 / P.r_st**2
    eq29 = P.sigma_t * (-s + np.sqrt(s**2 + 4 * P.alpha * c**2 / P.r_st**2)) / k
    assert np.allclose(sigma_0(P, P.sigma_t, omega)[0], eq29, rtol=1e-10)
    assert np.isclose(sigma_0(P, P.sigma_t, np.pi / 2)[0], P.sigma_t)   # cos w = 0 guarded
    assert np.isclose(sigma_0(P, P.sigma_t, 0.0)[0], P.sigma_s / np.sqrt(P.alpha))


@pytest.mark.parametrize("frac", [1.2, 2.0, 4.0, 8.0])
def test_unload_reload_on_softening_branch(frac):
    length, eps0 = 5.0, P.sigma_t / P.E0
    up = np.linspace(0, frac * eps0, 400)
    e_u = up[-1]
    down = np.linspace(e_u, 0.9 * e_u, 200)[1:]
    back = np.linspace(0.9 * e_u, 1.5 * e_u, 600)[1:]
    path = np.concatenate([up, down, back])
    sN, _ = run_path(P, length, path)
    i0 = len(up) - 1
    # unloading slope E0 while the stress stays positive
    seg = slice(i0, i0 + 20)
    slope = np.diff(sN[seg]) / np.diff(path[seg])
    assert np.allclose(slope, P.E0, rtol=1e-9)
    # never above the envelope of monotonic loading
    mono, _ = run_path(P, length, np.linspace(0, 1.5 * e_u, 3000))
    envelope = np.interp(path, np.linspace(0, 1.5 * e_u, 3000), mono)
    assert np.all(sN <= envelope + 1e-6 * P.sigma_t)
    # reloading rejoins the envelope
    assert abs(sN[-1] - envelope[-1]) < 1e-3 * P.sigma_t


def test_kt_rule_drops_stress_when_unloaded_far():
    eps0 = P.sigma_t / P.E0
    path = np.concatenate([np.linspace(0, 5 * eps0, 200), np.linspace(5 * eps0, 0.5 * eps0, 200)])
    sN, _ = run_path(P, 5.0, path)
    assert sN[-1] == 0.0


def test_compression_elastic_hardening_exponential():
    """eps_V = eps_N: eps_D = 0, r_DV = 0, H_c = H_c0 (eq 38); eq 33 piece by piece."""
    eps_c0 = P.sigma_c0 / P.E0
    eps_c1 = P.kappa_c0 * eps_c0
    e = -np.linspace(0, 1.6 * eps_c1, 8001)
    sN, _ = run_path(P, 5.0, e, None, e)
    y = -e
    Hc0 = P.Hc0_ratio * P.E0
    elastic = y < eps_c0 * 0.999
    assert np.allclose(sN[elastic], P.E0 * e[elastic])
    mid = (y > 1.01 * eps_c0) & (y < 0.99 * eps_c1)
    assert np.allclose(-sN[mid], P.sigma_c0 + (y[mid] - eps_c0) * Hc0, rtol=1e-10)
    sc1 = P.sigma_c0 + (eps_c1 - eps_c0) * Hc0
    tail = y > 1.01 * eps_c1
    assert np.allclose(-sN[tail], sc1 * np.exp((y[tail] - eps_c1) * Hc0 / sc1), rtol=1e-10)


def test_compression_hardening_modulus_depends_on_r_DV():
    """eps_V = eps_N/3: r_DV = 2 > kappa_c1 = 1, H_c = H_c0 / (1 + kappa_c2 (2 - 1))."""
    eps_c0 = P.sigma_c0 / P.E0
    eV = -np.linspace(0, 2 * eps_c0, 4001)
    eN = 3 * eV
    sN, _ = run_path(P, 5.0, eN, None, eV)
    y = -eV
    mid = (y > 1.05 * eps_c0) & (y < 1.9 * eps_c0)
    slope = np.diff(-sN[mid]) / np.diff(y[mid])
    assert np.allclose(slope, P.Hc0_ratio * P.E0 / (1 + P.kappa_c2 * 1.0), rtol=1e-8)


def test_r_DV_guard_at_zero_volumetric_strain():
    sbc, dN, dV = compressive_boundary(P, np.array([-1e-3, -1e-3]), np.array([0.0, 1e-20]))
    assert np.all(np.isfinite(sbc)) and np.all(np.isfinite(dN)) and np.all(np.isfinite(dV))
    assert np.isclose(sbc[0], sbc[1])


@pytest.mark.parametrize("sigma_N", [-5.0, -30.0, -80.0])
def test_friction_bounded_and_reached(sigma_N):
    eN0 = sigma_N / P.E0
    pre = np.linspace(0, eN0, 50)
    shear = np.linspace(0, 4e-3, 2000)
    eN = np.concatenate([pre, np.full_like(shear, eN0)])
    eT = np.concatenate([np.zeros_like(pre), shear])
    eV = eN.copy()
    sN, sT = run_path(P, 5.0, eN, eT, eV)
    sbs, _ = shear_boundary(P, sN)
    assert np.all(np.abs(sT) <= sbs + 1e-9)
    assert abs(abs(sT[-1]) - sbs[-1]) < 1e-9
    expected = P.sigma_s + (P.mu_0 - P.mu_inf) * P.sigma_N0 * (1 - np.exp(sigma_N / P.sigma_N0))
    assert np.isclose(sbs[-1], expected - P.mu_inf * sigma_N)


@pytest.mark.parametrize("frozen", [False, True])
def test_stress_continuous_across_zero_normal_strain(frozen):
    """Points with a random history, then eps_N just off 0 (most closed, half of them with
    their shear reversed so friction has slipped back), strained to -1e-12 and +1e-12: no
    stress jumps. On the total eps_T the tensile law (20) would flip sigma_T of the points
    whose shear stress opposes their shear strain, by up to 2 sigma_s."""
    n = 4000
    c, state, (eN, eT, eV), rng = random_states(P, n, seed=5)
    eT = eT - rng.uniform(0.0, 2.0, n) * eT
    near = 1e-7 * rng.uniform(-1.0, 0.25, n)
    state = facet_response(P, c, near, eT, 0.1 * eN, state, tangent="none").state
    assert np.sum(state.sigma_T * np.sign(state.eps_T) < -1.0) > 100     # opposed, > 1 MPa
    zero = np.zeros(n)
    r = [facet_response(P, c, np.full(n, d), eT, zero, state, tangent="none",
                        frozen_history=frozen) for d in (-1e-12, 1e-12)]
    assert np.max(np.abs(r[1].sigma_T - r[0].sigma_T)) < 1e-6        # MPa; E0 x 2e-12 = 6e-8
    assert np.max(np.abs(r[1].sigma_N - r[0].sigma_N)) < 1e-6


def _fd_tangent(c, E, state, h, frozen=False):
    fd = np.zeros((len(E[0]), 2, 3))
    for j in range(3):
        plus = [e.copy() for e in E]
        minus = [e.copy() for e in E]
        plus[j] += h
        minus[j] -= h
        rp = facet_response(P, c, *plus, state, tangent="none", frozen_history=frozen)
        rm = facet_response(P, c, *minus, state, tangent="none", frozen_history=frozen)
        fd[:, 0, j] = (rp.sigma_N - rm.sigma_N) / (2 * h)
        fd[:, 1, j] = (rp.sigma_T - rm.sigma_T) / (2 * h)
    return fd


def test_tangent_matches_central_differences():
    n = 4000
    c, state, (eN, eT, eV), rng = random_states(P, n)
    d = rng.normal(size=(3, n)) * np.array([[5e-5], [5e-5], [2e-4]])
    E = [eN + d[0], eT + d[1], eV + d[2]]
    r = facet_response(P, c, *E, state)
    fd, fd_half = _fd_tangent(c, E, state, 1e-9), _fd_tangent(c, E, state, 2.5e-10)
    scale = np.maximum(np.linalg.norm(fd, axis=(1, 2)), 1e-3 * P.E0)
    # away from kinks: where two step sizes agree the response is smooth at this point
    smooth = np.linalg.norm(fd - fd_half, axis=(1, 2)) < 1e-7 * scale
    assert smooth.mean() > 0.95
    err = np.linalg.norm(r.tangent - fd, axis=(1, 2)) / scale
    assert err[smooth].max() < 1e-6
    # every regime was exercised: softening, crushing, frictional sliding
    ten = E[0] > 0
    softening = ten & (r.state.eps_N_max > P.sigma_t / P.E0) & smooth
    crushed = ~ten & np.isclose(r.sigma_N, -compressive_boundary(P, E[0], E[2])[0]) & smooth
    sliding = ~ten & np.isclose(np.abs(r.sigma_T), shear_boundary(P, r.sigma_N)[0]) & smooth
    assert softening.sum() > 100 and crushed.sum() > 50 and sliding.sum() > 50


def test_frozen_history_holds_the_tensile_boundary_and_its_tangent():
    """Explicit softening: within a step the maxima stay at the committed ones and a point
    pulled past the held boundary goes on along its secant sigma_bt / eps_max (elastic before
    the peak), a positive stiffness; committing the full law afterwards softens it."""
    c = tension_constants(P, np.array([5.0]))
    eps0 = P.sigma_t / P.E0
    zero = np.zeros(1)

    def commit(e, state):
        return facet_response(P, c, np.array([e]), zero, zero, state).state

    pre = commit(0.9 * eps0, FacetState.virgin(1))
    held = facet_response(P, c, np.array([3.0 * eps0]), zero, zero, pre, frozen_history=True)
    assert held.sigma_N[0] == pytest.approx(3.0 * P.sigma_t, rel=1e-12)   # E0 eps
    soft = commit(2.0 * eps0, pre)
    s_b = soft.sigma_N[0]
    assert s_b < 0.9 * P.sigma_t
    held = facet_response(P, c, np.array([2.5 * eps0]), zero, zero, soft, frozen_history=True)
    full = facet_response(P, c, np.array([2.5 * eps0]), zero, zero, soft)
    assert held.sigma_N[0] == pytest.approx(1.25 * s_b, rel=1e-12)        # the secant
    assert held.tangent[0, 0, 0] == pytest.approx(s_b / (2.0 * eps0), rel=1e-9)
    assert full.sigma_N[0] < s_b                                          # softened
    assert held.state.eps_N_max[0] == soft.eps_N_max[0]
    # consistent tangent of the held law on random states, as for the full law
    n = 4000
    c, state, (eN, eT, eV), rng = random_states(P, n, seed=3)
    d = rng.normal(size=(3, n)) * np.array([[5e-5], [5e-5], [2e-4]])
    E = [eN + d[0], eT + d[1], eV + d[2]]
    r = facet_response(P, c, *E, state, frozen_history=True)
    fd = _fd_tangent(c, E, state, 1e-9, frozen=True)
    fd_half = _fd_tangent(c, E, state, 2.5e-10, frozen=True)
    scale = np.maximum(np.linalg.norm(fd, axis=(1, 2)), 1e-3 * P.E0)
    smooth = np.linalg.norm(fd - fd_half, axis=(1, 2)) < 1e-7 * scale
    assert smooth.mean() > 0.95
    assert (np.linalg.norm(r.tangent - fd, axis=(1, 2)) / scale)[smooth].max() < 1e-6


def test_secant_is_positive_semidefinite_and_elastic_mode():
    n = 2000
    c, state, (eN, eT, eV), _ = random_states(P, n, seed=3)
    r = facet_response(P, c, eN * 1.1, eT * 1.1, eV * 1.1, state, tangent="secant")
    eig = np.linalg.eigvalsh(r.tangent[:, :, :2])
    assert eig.min() >= 0
    e = facet_response(P, c, eN, eT, eV, state, elastic=True)
    assert np.allclose(e.sigma_N, P.E0 * eN) and np.allclose(e.sigma_T, P.alpha * P.E0 * eT)


def test_batch_equals_one_by_one_bitwise():
    n = 300
    c, state, (eN, eT, eV), rng = random_states(P, n, seed=5)
    E = [eN * 1.05 + 1e-5, eT * 0.9, eV * 1.1]
    batch = facet_response(P, c, *E, state)
    for k in range(n):
        one = facet_response(P, TensionConstants(c.sigma_t[k:k + 1], c.H_t[k:k + 1]),
                             *(e[k:k + 1] for e in E), state.take(slice(k, k + 1)))
        assert one.sigma_N[0] == batch.sigma_N[k] and one.sigma_T[0] == batch.sigma_T[k]
        assert np.array_equal(one.tangent[0], batch.tangent[k])


def test_no_nan_on_extreme_finite_input():
    vals = np.array([0.0, 1e-300, -1e-300, 1e-16, -1e-16, 1e-3, -1e-3, 1.0, -1.0, 1e3, -1e3])
    eN, eT, eV = (g.ravel() for g in np.meshgrid(vals, vals, vals))
    c = tension_constants(P, np.full(eN.size, 5.0))
    state = FacetState.virgin(eN.size)
    for _ in range(2):
        r = facet_response(P, c, eN, eT, eV, state)
        assert np.all(np.isfinite(r.sigma_N)) and np.all(np.isfinite(r.sigma_T))
        assert np.all(np.isfinite(r.tangent))
        state = r.state
        eN, eT = eN[::-1].copy(), eT * 0.5


def test_table1_case_file_equals_defaults():
    from conftest import CASES

    from ldpm_implicit.mechanics.params import read_params

    assert read_params(CASES / "material_table1.toml") == FacetParams()


@pytest.mark.parametrize("key,value", [("alpha", "0.0"), ("sigma_t", "-1.0"), ("n_t", "-0.5"),
                                       ("mu_0", "0.0\nmu_inf = 0.1"), ("k_t", "1.5"),
                                       ("E0", '"stiff"'), ("sigma_tt", "3.0")])
def test_invalid_parameters_one_line_error(tmp_path, capsys, key, value):
    params = tmp_path / "p.toml"
    params.write_text(f"[material]\n{key} = {value}\n")
    path = tmp_path / "path.csv"
    path.write_text("eps_N,eps_T,eps_V\n1e-5,0,0\n")
    code = main(["facet-path", "--params", str(params), "--path", str(path), "--length", "5",
                 "-o", str(tmp_path / "out.csv")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert (key.split()[0] if key != "mu_0" else "mu_0") in err


def test_facet_path_cli(tmp_path):
    eps0 = P.sigma_t / P.E0
    e = np.linspace(0, 20 * eps0, 2001)
    path = tmp_path / "path.csv"
    np.savetxt(path, np.column_stack([e, 0 * e, 0 * e]), delimiter=",",
               header="eps_N,eps_T,eps_V", comments="")
    assert main(["facet-path", "--path", str(path), "--length", "5", "-o",
                 str(tmp_path / "out.csv")]) == 0
    lines = (tmp_path / "out.csv").read_text().splitlines()
    assert lines[0].startswith("eps_N,eps_T,eps_V,sigma_N,sigma_T")
    out = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    assert abs(out[:, 3].max() - P.sigma_t) < 1e-2
    assert np.allclose(out[:, 0], e)
