"""The compiled facet law (mechanics/law_kernel.py, what model.evaluate runs) against the numpy
law it restates (model.evaluate_reference: facet_law.facet_response with the platen
handling), and the compiled energy terms and IMPL-EX's tension secants against the numpy
code they replaced: the same numbers along random strain histories that open,
close, crush, slip and unload every kind of point, with every tangent, the history free or
held. Measured: equal to the bit on this machine; asserted to 1e-12 (what another libm's
sin / exp may move)."""

from dataclasses import replace

import numpy as np
import pytest
from support import specimen

from ldpm_implicit.mechanics.contact import PlatenContact
from ldpm_implicit.mechanics.model import evaluate, evaluate_reference
from ldpm_implicit.solvers.energy import (
    Committed,
    Energy,
    _book_dissipation,
    _point_work,
    account,
    elastic_energy,
    elastic_energy_reference,
    path_work,
    path_work_reference,
)
from ldpm_implicit.solvers.static import respond

CASE = {"seed": 2, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}}
FIELDS = ("eps_N", "eps_T", "eps_N_max", "eps_T_max", "eps_T_slip", "sigma_N", "sigma_T")


def _close(a, b, rtol=1e-12):
    scale = np.abs(a).max() if np.size(a) else 0.0
    return np.allclose(a, b, rtol=rtol, atol=rtol * scale + 1e-300)


def _walk(lattice, n, steps=120, seed=5, size=4e-5):
    """DOF vectors of a random walk whose strains reach ~ +-1e-3 (``size`` 4e-5), drifting
    into compression for the first half and out of it after (cracks open and close, shear
    slips, facets crush where the walk piles up)."""
    rng = np.random.default_rng(seed)
    scale = size * lattice.height
    q = np.zeros(n)
    for step in range(steps):
        q = q + scale * (rng.standard_normal(n) + 0.3 * (-1.0 if step < steps // 2 else 0.6))
        yield q


@pytest.mark.parametrize("platens, law, n_t", [
    ("frictionless", "ldpm", 1.0), ("bonded", "ldpm", 1.0), ("bonded", "elastic", 1.0),
    ("friction", "ldpm", 1.0), ("unilateral", "ldpm", 1.0),
    ("frictionless", "ldpm", 1.5)])     # (30)'s powers: the kernel skips them at n_t = 1
def test_compiled_law_is_the_numpy_law(platens, law, n_t):
    contact = platens in ("friction", "unilateral")
    _, lattice, problem = specimen({**CASE, "material": {"law": law, "n_t": n_t}},
                                   platens="bonded" if contact else platens)
    system = problem.system
    if contact:     # bearings that carry no tension; Coulomb platens (mu = 0.3)
        m = system.model
        mu = np.where(m.platen_point, 0.3, np.nan) if platens == "friction" else \
            np.full(m.kin.n_points, np.nan)
        system.model = replace(m, contact=PlatenContact(m.platen_point.copy(), mu))
    model, pts = system.model, system.points
    seen = {"open": 0, "crushed": 0, "closed_after_open": 0, "slipping": 0}
    for k, q in enumerate(_walk(lattice, model.n_dofs)):
        eps = system.assembler.strains(q)
        for tangent in ("none", "consistent", "secant", "compression"):
            for frozen in (False, True):
                held = system.state if not frozen or k % 2 else system.held or system.state
                a = evaluate_reference(model, eps, held, pts, tangent, frozen)
                b = evaluate(model, eps, held, pts, tangent, frozen)
                for name in FIELDS:
                    assert _close(getattr(a.state, name), getattr(b.state, name)), \
                        (tangent, frozen, name)
                assert np.array_equal(a.state.yielded, b.state.yielded)
                assert _close(a.sigma_N, b.sigma_N) and _close(a.sigma_T, b.sigma_T)
                if tangent == "none":
                    assert b.tangent is None
                else:
                    assert _close(a.tangent, b.tangent), (tangent, frozen)
        res = evaluate_reference(model, eps, system.state, pts, "none")
        old = system.state
        seen["open"] += int(np.sum(res.state.eps_N > 0))
        seen["crushed"] += int(np.sum(res.state.yielded & ~old.yielded))
        seen["closed_after_open"] += int(np.sum((old.eps_N > 0) & (res.state.eps_N <= 0)))
        seen["slipping"] += int(np.sum(np.abs(res.state.eps_T_slip - old.eps_T_slip) > 0))
        plat = model.platen_point
        if platens == "unilateral":      # measured 845 openings over the walk
            seen["bearing open"] = seen.get("bearing open", 0) + int(
                np.sum(plat & (eps[0] > 0) & (res.sigma_N == 0)))
        if platens == "friction":        # measured 104 points sliding at mu |sigma_N|
            seen["platen sliding"] = seen.get("platen sliding", 0) + int(np.sum(
                plat & (res.sigma_T != 0)
                & np.isclose(np.abs(res.sigma_T), 0.3 * np.abs(res.sigma_N))))
        system.held = old
        system.state = res.state      # both go on from the numpy law's commit
    problem.destroy()
    if law == "ldpm":
        assert min(seen.values()) > 0, seen


def test_the_compiled_energy_sums_are_numpys():
    """energy.account books each point's work less its change of stored energy through
    kernels.book_step: the same tension and compression sums as numpy's _point_work and
    _book_dissipation (the code it replaced) along a random walk; the compiled strains,
    internal force and stored energy (to the bit) are numpy's too."""
    _, lattice, problem = specimen(CASE)
    system = problem.system
    f_hat = system.model.load_direction
    w = system.model.kin.weight[system.points]
    e_c, e_np = Energy(len(system.points)), Energy(len(system.points))
    q_old = np.zeros(system.model.n_dofs)
    f_old = respond(system, q_old, "none")[0]
    asm = system.assembler
    for q in _walk(lattice, system.model.n_dofs, steps=60):
        f, res = respond(system, q, "none")
        # the compiled strains and force against numpy's (Kinematics.strains; the force's
        # numpy path, taken with a volumetric stress)
        for a, b in zip(asm.strains(q), system.model.kin.strains(q)):
            assert _close(a, b)
        zero = np.zeros(len(w))
        assert _close(f, asm.internal_force(res.sigma_N, res.sigma_T, zero))
        assert (elastic_energy(system, res.state).tobytes()
                == elastic_energy_reference(system, res.state).tobytes())
        account(e_c, system, Committed(q, 0.0, f, res.state), q_old, 0.0, f_old, f_hat)
        _book_dissipation(e_np, system, _point_work(w, system.state, res.state), res.state)
        assert _close(e_np.tension, e_c.tension, 1e-10)
        assert _close(e_np.compression, e_c.compression, 1e-10)
        system.state, q_old, f_old = res.state, q, f
    assert np.any(e_np.tension != 0) and np.any(e_np.compression != 0)
    problem.destroy()


def _secants_numpy(system, res):
    """implex_law.linear_law's tension secants as numpy had them before 262e43c (the
    oracle of the compiled tension_secants): (s0, S) without chords or a least stiffness."""
    from ldpm_implicit.mechanics.facet_law import tensile_boundary
    from ldpm_implicit.mechanics.model import TANGENT_FLOOR

    model, pts = system.model, system.points
    p, a = model.params, model.params.alpha
    S, st, old = res.tangent.copy(), res.state, system.state
    it = np.flatnonzero(~model.platen_point[pts] & (st.eps_N > 0))
    eN, eT = st.eps_N[it], st.eps_T[it] - st.eps_T_slip[it]
    s_eff = np.sqrt(st.sigma_N[it]**2 + st.sigma_T[it]**2 / a)
    e_eff = np.sqrt(eN**2 + a * eT**2)
    omega = np.arctan2(eN, np.sqrt(a) * np.abs(eT))
    eps_max = np.sqrt(st.eps_N_max[it]**2 + a * st.eps_T_max[it]**2)
    sbt = tensile_boundary(p, model.const.sigma_t[pts[it]], model.const.H_t[pts[it]], omega,
                           eps_max)[0]
    closed = e_eff <= p.k_t * (eps_max - sbt / p.E0)
    live = ~closed & (sbt > 0) & (e_eff > 1e-14)
    soft = live & (s_eff >= (1 - 1e-6) * sbt)
    inside = live & ~soft & (s_eff > 0)
    gap = live & ~soft & ~inside
    floor = TANGENT_FLOOR * p.E0
    kk = np.zeros(len(it))
    kk[soft] = s_eff[soft] / e_eff[soft]
    kk[inside] = p.E0
    kk[gap] = np.minimum(p.E0, sbt[gap] / e_eff[gap])
    S[it] = 0.0
    S[it, 0, 0] = kk + floor
    S[it, 1, 1] = a * (kk + floor)
    s0 = np.stack([old.sigma_N, old.sigma_T], axis=-1)
    on = it[soft]
    s0[on, 0] = kk[soft] * old.eps_N[on]
    s0[on, 1] = a * kk[soft] * (old.eps_T[on] - st.eps_T_slip[on])
    return s0, S, (int(soft.sum()), int(inside.sum()), int(gap.sum()))


def test_implex_linear_law_secants_are_numpys():
    from ldpm_implicit.solvers.implex_law import linear_law

    _, lattice, problem = specimen(CASE)
    system = problem.system
    model, pts = system.model, system.points
    kinds = np.zeros(3, int)
    for q in _walk(lattice, model.n_dofs, steps=60):
        eps = system.assembler.strains(q)
        res = evaluate(model, eps, system.state, pts, "compression")
        s0, S = linear_law(system, eps, 0.0, None, response=res)
        s0_np, S_np, seen = _secants_numpy(system, res)
        assert _close(s0, s0_np) and _close(S, S_np)
        kinds += seen
        system.state = evaluate_reference(model, eps, system.state, pts, "none").state
    assert np.all(kinds > 0), kinds          # soft, inside and gap points all met
    problem.destroy()


def _extrapolated_numpy(eps_n, de_last, de_prev, r, growth):
    """implex_law.extrapolated as numpy had it (the definition the compiled sum restates)."""
    steady = np.sum(de_last[:2] * de_prev[:2], axis=0) >= 0.0
    out = []
    for e, d, dp in zip(eps_n, de_last, de_prev):
        step = r * d
        if growth > 0.0:
            cap = np.abs(step) * growth
            step = step + np.where(np.abs(d) > np.abs(dp),
                                   np.clip((d - dp) * (r * (1 + r) / 2), -cap, cap), 0.0)
        out.append(e + np.where(steady, step, 0.0))
    return tuple(out)


def test_implex_extrapolation_and_stiffness_floor_are_numpys():
    """The extrapolated strains (kernels.extrapolate_into) and linear_law's least stiffness
    (in place on the diagonals) give numpy's numbers to the bit: increments that grow,
    shrink, alternate and vanish, with and without the lead."""
    from ldpm_implicit.solvers.implex_law import extrapolated, linear_law

    rng = np.random.default_rng(11)
    n = 2000
    grew = 0
    for r in (0.4, 1.0, 1.7):
        de = rng.normal(size=(2, 3, n)) * 1e-4
        de[:, :, rng.random(n) < 0.2] = 0.0
        eps_n = tuple(rng.normal(size=(3, n)) * 1e-3)
        for growth in (0.0, 0.5, 1.0):
            got = extrapolated(eps_n, de[0], de[1], r, growth)
            want = _extrapolated_numpy(eps_n, de[0], de[1], r, growth)
            assert all(a.tobytes() == b.tobytes() for a, b in zip(got, want))
        grew += int(np.sum(np.abs(de[0]) > np.abs(de[1])))
    assert grew > 1000                     # the lead's branch was taken

    _, lattice, problem = specimen(CASE)
    system = problem.system
    model, pts = system.model, system.points
    p = model.params
    for q in _walk(lattice, model.n_dofs, steps=30):
        eps = system.assembler.strains(q)
        res = evaluate(model, eps, system.state, pts, "compression")
        _, S = linear_law(system, eps, 3e-4, None, response=res)
        _, S_np = linear_law(system, eps, 0.0, None, response=res)
        inner = ~model.platen_point[pts]
        S_np[inner, 0, 0] = np.maximum(S_np[inner, 0, 0], 3e-4 * p.E0)
        S_np[inner, 1, 1] = np.maximum(S_np[inner, 1, 1], 3e-4 * p.alpha * p.E0)
        assert S.tobytes() == S_np.tobytes()
        system.state = evaluate_reference(model, eps, system.state, pts, "none").state
    problem.destroy()


def test_the_law_kernels_shortcuts_change_no_bit(monkeypatch):
    """law_kernel's two shortcuts, a tension point under the least strength of any direction
    without its boundary's atan2, sin, cos, powers and exp, and a compression point within
    sigma_s without friction's exp, give the whole law's numbers to the bit: every tangent,
    history free or held, along the random walk, against the kernel with both off (its
    constants [20] and [21] zero)."""
    import ldpm_implicit.mechanics.law_kernel as lk

    full = lk.law_constants

    def without_shortcuts(p, floor):
        c = full(p, floor).copy()
        c[20] = c[21] = c[22] = 0.0
        return c

    _, lattice, problem = specimen(CASE)
    system = problem.system
    model, pts = system.model, system.points
    p = model.params
    assert full(p, 0.0)[22] == 1.0      # n_t = 1: (30) without its powers, checked too
    least = full(p, 0.0)[20] * model.const.sigma_t[pts]
    under, sticking = 0, 0
    # a walk that stays under the strength first (~ +-1e-5), then one past it
    walks = (_walk(lattice, model.n_dofs, steps=20, size=4e-7),
             _walk(lattice, model.n_dofs, steps=40, seed=6))
    for q in (q for walk in walks for q in walk):
        eps = system.assembler.strains(q)
        for tangent in ("none", "consistent", "secant", "compression"):
            for frozen in (False, True):
                a = evaluate(model, eps, system.state, pts, tangent, frozen)
                monkeypatch.setattr(lk, "law_constants", without_shortcuts)
                b = evaluate(model, eps, system.state, pts, tangent, frozen)
                monkeypatch.setattr(lk, "law_constants", full)
                for name in (*FIELDS, "yielded"):
                    assert getattr(a.state, name).tobytes() == getattr(b.state, name).tobytes()
                if tangent != "none":
                    assert a.tangent.tobytes() == b.tangent.tobytes(), (tangent, frozen)
        new = evaluate(model, eps, system.state, pts, "none").state
        e_max = np.sqrt(new.eps_N_max**2 + p.alpha * new.eps_T_max**2)
        under += int(np.sum((eps[0] > 0) & (p.E0 * e_max < least)))
        sticking += int(np.sum((eps[0] <= 0) & (np.abs(new.sigma_T) < p.sigma_s)))
        system.state = new
    problem.destroy()
    # both shortcuts taken (measured 788 and 1603 times), and the law's other branches (the
    # second walk's)
    assert under > 500 and sticking > 1000, (under, sticking)


@pytest.mark.parametrize("platens", ["frictionless", "friction"])
def test_compiled_path_work_is_numpys(platens):
    """energy.path_work (what account_path books a marked step by) gives the numpy loop's
    numbers to the bit, law increment by law increment along steps that crack, crush and
    slip, with the contact laws too."""
    _, lattice, problem = specimen(CASE, platens="bonded" if platens == "friction"
                                   else platens)
    system = problem.system
    if platens == "friction":
        m = system.model
        system.model = replace(m, contact=PlatenContact(
            m.platen_point.copy(), np.where(m.platen_point, 0.3, np.nan)))
    asm, model = system.assembler, system.model
    e0 = asm.strains(np.zeros(model.n_dofs))
    cracked = 0
    for q in _walk(lattice, model.n_dofs, steps=30, seed=6, size=1.2e-4):
        e1 = asm.strains(q)
        a = path_work(system, e0, e1, 16)
        b = path_work_reference(system, e0, e1, 16)
        assert a.tobytes() == b.tobytes()
        assert not np.array_equal(a, path_work(system, e0, e1, 8))   # the increments count
        new = evaluate(model, e1, system.state, system.points, "none").state
        cracked += int(np.sum(new.eps_N_max > 2 * system.model.const.sigma_t[system.points]
                              / model.params.E0))
        system.state, e0 = new, e1
    problem.destroy()
    assert cracked > 1000, cracked
