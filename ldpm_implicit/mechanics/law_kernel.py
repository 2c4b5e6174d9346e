"""The facet law compiled (numba): ``model.evaluate`` point by point.

In numpy the law is ~200 array operations over the points (1.3-1.9 ms on the paper
specimen's 3 184 points, most of it the operations' own overhead: the arrays are short), the
largest share of an IMPL-EX or Newton step and twice the rest of an explicit one. These loops
are ``facet_law.facet_response`` with ``model.evaluate``'s platen handling (platen points
elastic, frictionless ones without shear, the tangent's floor), operation for operation in
the same order, so that they give the same numbers to the bit: the numpy law stays the
definition (it reads like the paper), and tests/test_law_kernel.py drives both through
random histories of tension, compression, unloading and crossing eps_N = 0 with every
tangent and asserts that they agree. Shortcuts skip work whose result is known: a tension
point without a tangent under the least strength of any direction (its boundary's
transcendental functions), a compression point within sigma_s (friction's exp), and (30)'s
two powers at n_t = 1; the same test file checks them against the kernel without them, to
the bit (together they take 16-18 % off the law's time in an explicit run, 6 % in an IMPL-EX
run: bench_law_shortcuts.py, docs/solvers.md). ``path_work`` is energy.account_path's loop of law
increments. The equation numbers are facet_law.py's.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from .facet_law import TINY_STRAIN

TANGENTS = {"none": 0, "consistent": 1, "secant": 2, "compression": 3}


@lru_cache(maxsize=16)
def law_constants(p, floor: float) -> np.ndarray:
    """FacetParams (and the tangent's floor x E0) as the array the kernels read."""
    k = p.alpha / p.r_st**2
    # [20]: x sigma_t, under the least sigma_0 of (29) in any direction, 2 / max(s + q), with
    # s + q <= 1 + sqrt(1 + 4 k); the margin covers the rounding of sigma_0 (_tension_point)
    # [21]: friction's boundary (42) is at least sigma_s at every sigma_N <= 0 (_compression_point)
    # [22]: n_t = 1, (30) without its powers (x**1 = x, x**0 = 1: exact in any libm)
    least_strength = (1.0 - 1e-9) * 2.0 / (1.0 + np.sqrt(1.0 + 4.0 * k))
    bounded_friction = float(p.mu_0 >= p.mu_inf >= 0.0 and p.sigma_N0 > 0.0
                             and p.sigma_s >= 0.0)
    return np.array([p.E0, p.alpha, p.sigma_s, p.r_st, p.n_t, p.k_t, p.sigma_c0, p.kappa_c0,
                     p.beta, p.Hc0_ratio, p.kappa_c1, p.kappa_c2, p.Ed_ratio, p.mu_0, p.mu_inf,
                     p.sigma_N0, p.alpha * p.E0, floor * p.E0, floor * p.alpha * p.E0, k,
                     least_strength, bounded_friction, float(p.n_t == 1.0)])


@njit(cache=True, inline="always")
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, inline="always")
def _tension_point(c, tangent, frozen, sigma_t, H_t, eN, eT_total, oeN, oeT, osN, osT,
                   oeNmax, oeTmax, oslip, D):
    """(17)-(20), (26)-(31) at one point from its committed state: (sN, sT, eN_max,
    eT_max, slip); the tangent (1 consistent, 2 secant) into D[:, :2]."""
    E0, a, ss, n_t, k_t = c[0], c[1], c[2], c[4], c[5]
    was_open = oeN > 0.0
    t_raw = osT + a * E0 * (eT_total - oeT)
    t0 = min(max(t_raw, -ss), ss)
    slip = oslip if was_open else eT_total - t0 / (a * E0)
    dslip_free = was_open or abs(t_raw) < ss
    eT = eT_total - slip
    eps = math.sqrt(eN * eN + a * eT * eT)                                  # (17)
    aT = abs(eT)
    omega = math.atan2(eN, math.sqrt(a) * aT)                                # (18)
    grow_N, grow_T = eN > oeNmax, aT > oeTmax
    if frozen:
        grow_N = grow_T = False
    eN_max = eN if grow_N else oeNmax                                        # (28)
    eT_max = aT if grow_T else oeTmax
    eps_max = math.sqrt(eN_max * eN_max + a * eT_max * eT_max)
    e_committed = math.sqrt(oeN**2 + a * (oeT - oslip) ** 2)
    s_old = math.sqrt(osN**2 + osT**2 / a) if was_open else 0.0
    e_old = e_committed if was_open else 0.0
    trial = s_old + E0 * (eps - e_old)
    # without a tangent, a point whose strain maximum and trial stress are under the least
    # sigma_0 of any direction is inside its boundary (27) (sigma_bt = sigma_0 > trial),
    # and with k_t > 0 the k_t rule cannot close or ramp it (its threshold is negative):
    # (26) is max(0, trial), the same numbers as the whole law below without its atan2,
    # sin, cos, two powers and exp (the elastic points of a run: most before its peak)
    least = c[20] * sigma_t
    if (tangent == 0 and not frozen and k_t > 0.0 and eps > 0.0 and E0 * eps_max < least
            and trial < least):
        sigma = max(0.0, trial)
        unstrained = eps <= TINY_STRAIN
        ratio = E0 if unstrained else sigma / eps
        return ratio * eN, ratio * a * eT, eN_max, eT_max, slip
    # sigma_0 (29) and H (30) with their derivatives in omega
    k = c[19]                     # alpha / r_st^2, as facet_law.sigma_0 has it
    s, co = math.sin(omega), math.cos(omega)
    q = math.sqrt(s * s + 4.0 * k * co * co)
    s0 = 2.0 * sigma_t / (s + q)
    ds0 = -2.0 * sigma_t * (co + s * co * (1.0 - 4.0 * k) / q) / (s + q) ** 2
    x = 2.0 * omega / math.pi
    if c[22] > 0.0:       # n_t = 1: x**1 = x and x**0 = 1 exactly, without the two powers
        H = H_t * x
        dH = H_t * n_t * 2.0 / math.pi if x > 0.0 else 0.0
    else:
        H = H_t * x**n_t
        dH = H_t * n_t * x ** (n_t - 1.0) * 2.0 / math.pi if x > 0.0 else 0.0
    # the boundary (27) and its derivatives in eps_max and omega
    over = eps_max - s0 / E0
    z = over if over > 0.0 else 0.0
    g = math.exp(-H * z / s0)
    sbt = s0 * g
    dz = -ds0 / E0 if over > 0.0 else 0.0
    dg = g * (-(dH * z + H * dz) / s0 + H * z * ds0 / s0**2)
    dsbt_dmax = -H * g if over >= 0.0 else 0.0
    dsbt_dw = ds0 * g + s0 * dg
    threshold = k_t * (eps_max - sbt / E0)
    ramped = False
    if frozen:
        closed = was_open and e_committed <= threshold
    else:
        closed = eps <= threshold
        ramp = E0 * (eps - threshold)
        ramped = (not closed) and was_open and e_committed <= threshold and ramp < sbt
        if ramped:
            sbt = ramp
    if closed:
        sbt = 0.0
    on_boundary = trial >= sbt
    sigma = min(sbt, max(0.0, trial))                                        # (26)
    kf = E0
    capped = True
    em_held = 1.0
    if frozen:
        held_max = eps_max > TINY_STRAIN
        em_held = eps_max if held_max else 1.0
        capped = (not held_max) or sbt >= E0 * em_held
        kf = E0 if capped else sbt / em_held
        if on_boundary:
            sigma = sbt + kf / E0 * (trial - sbt)
    unstrained = eps <= TINY_STRAIN
    safe = 1.0 if unstrained else eps
    ratio = E0 if unstrained else sigma / safe
    sN, sT = ratio * eN, ratio * a * eT                                      # (19), (20)
    if tangent == 0:
        return sN, sT, eN_max, eT_max, slip
    if tangent == 2:
        D[0, 0], D[0, 1], D[1, 0], D[1, 1] = ratio, 0.0, 0.0, a * ratio
        return sN, sT, eN_max, eT_max, slip
    de0, de1 = eN / safe, a * eT / safe
    r2 = 1.0 if unstrained else eps * eps
    sg = _sign(eT)
    dw0, dw1 = math.sqrt(a) * aT / r2, -math.sqrt(a) * eN * sg / r2
    em = eps_max if eps_max > 0.0 else 1.0
    dmax0 = eN_max / em if grow_N else 0.0
    dmax1 = a * eT_max * sg / em if grow_T else 0.0
    d_sbt0 = dsbt_dmax * dmax0 + dsbt_dw * dw0
    d_sbt1 = dsbt_dmax * dmax1 + dsbt_dw * dw1
    live = 0.0 if closed else 1.0
    db0, db1 = live * d_sbt0, live * d_sbt1
    if ramped:
        db0 = E0 * (de0 - k_t * dmax0) + k_t * d_sbt0
        db1 = E0 * (de1 - k_t * dmax1) + k_t * d_sbt1
    es0, es1 = E0 * de0, E0 * de1
    if frozen:
        dk0 = 0.0 if capped else db0 / em_held
        dk1 = 0.0 if capped else db1 / em_held
        db0 = db0 * (1.0 - kf / E0) + (kf / E0) * es0 + ((trial - sbt) / E0) * dk0
        db1 = db1 * (1.0 - kf / E0) + (kf / E0) * es1 + ((trial - sbt) / E0) * dk1
    if on_boundary:
        ds_0, ds_1 = db0, db1
    elif trial > 0.0:
        ds_0, ds_1 = es0, es1
    else:
        ds_0, ds_1 = 0.0, 0.0
    dir0, dir1 = eN / safe, a * eT / safe
    D[0, 0] = dir0 * ds_0 + ratio - ratio * dir0 * de0
    D[0, 1] = dir0 * ds_1 - ratio * dir0 * de1
    D[1, 0] = dir1 * ds_0 - ratio * dir1 * de0
    D[1, 1] = dir1 * ds_1 + a * ratio - ratio * dir1 * de1
    if unstrained:
        D[0, 0], D[0, 1], D[1, 0], D[1, 1] = E0, 0.0, 0.0, a * E0
    free = 1.0 if dslip_free else 0.0
    D[0, 1] *= free
    D[1, 1] *= free
    return sN, sT, eN_max, eT_max, slip


@njit(cache=True, inline="always")
def _compression_point(c, tangent, frozen, sigma_t, H_t, eN, eT, eV, oeN, oeT, osN, osT,
                       oeNmax, oeTmax, oyield, oslip, D, Dt):
    """(32)-(42) at one point from its committed state: (sN, sT, yielded, slip); the
    tangent (1 consistent, 2 secant) into D (Dt: a scratch 2 x 3 for the tensile
    branch's)."""
    E0, sc0, kc0, beta = c[0], c[6], c[7], c[8]
    Hc0_ratio, kc1, kc2, Ed_ratio = c[9], c[10], c[11], c[12]
    mu_0, mu_inf, sN0, ss = c[13], c[14], c[15], c[2]
    eps_c0 = sc0 / E0                                                        # (35)
    eps_c1 = kc0 * eps_c0                                                    # (37)
    eps_D = eN - eV
    y = -(eV + beta * eps_D)                                                 # (34)
    g = 1e-2 * eps_c0
    v_comp = eV < -g
    v = eV if v_comp else -g
    r = eps_D / v
    dr0 = 1.0 / v
    dr1 = -1.0 / v - (eps_D / v**2 if v_comp else 0.0)
    Hc0 = Hc0_ratio * E0
    excess = max(r - kc1, 0.0)
    Hc = Hc0 / (1.0 + kc2 * excess)                                          # (38)
    dHc_dr = -Hc0 * kc2 / (1.0 + kc2 * excess) ** 2 if r > kc1 else 0.0
    sc1 = sc0 + (eps_c1 - eps_c0) * Hc                                       # (39)
    lin = y <= eps_c1
    eu = 1.0 if lin else math.exp(min((y - eps_c1) * Hc / sc1, 500.0))
    sbc = sc0 + max(y - eps_c0, 0.0) * Hc if lin else sc1 * eu               # (33)
    was_closed = oeN <= 0.0
    E = Ed_ratio * E0 if oyield else E0
    trial_N = osN + E * (eN - oeN) if was_closed else E0 * eN
    crushed = trial_N < -sbc
    yielded = oyield or crushed
    sN = max(-sbc, min(0.0, trial_N))                                        # (32)
    ET = c[16]
    dtrial = ET
    if was_closed:
        trial_T = osT + ET * (eT - oeT)                                      # (40)
    else:   # from the tensile branch's shear at eps_N = 0 (continuous across it)
        trial_T = _tension_point(c, 1 if tangent != 0 else 0, frozen, sigma_t, H_t, 0.0,
                                 eT, oeN, oeT, osN, osT, oeNmax, oeTmax, oslip, Dt)[1]
        if tangent != 0:
            dtrial = Dt[1, 1]
    # (42) is at least sigma_s (sigma_N <= 0, mu_0 >= mu_inf >= 0): within it a point
    # sticks whatever sigma_N is, without its exp
    sliding = False
    sbs = dbs = 0.0
    if not (c[21] > 0.0 and sN <= 0.0 and abs(trial_T) <= ss):
        e = math.exp(sN / sN0)
        sbs = max(ss + (mu_0 - mu_inf) * sN0 * (1.0 - e) - mu_inf * sN, 0.0)  # (42)
        dbs = -(mu_0 - mu_inf) * e - mu_inf
        sliding = abs(trial_T) > sbs
    sT = _sign(trial_T) * sbs if sliding else trial_T                        # (41)
    slip = eT - sT / ET
    if tangent == 0:
        return sN, sT, yielded, slip
    D[:, :] = 0.0
    if tangent == 2:
        D[0, 0], D[1, 1] = E, ET
        return sN, sT, yielded, slip
    if lin:
        ds_dy = Hc if y > eps_c0 else 0.0
        ds_dH = max(y - eps_c0, 0.0)
    else:
        ds_dy = Hc * eu
        du_dH = (y - eps_c1) * (sc1 - Hc * (eps_c1 - eps_c0)) / sc1**2
        ds_dH = (eps_c1 - eps_c0) * eu + sc1 * eu * du_dH
    dN = ds_dy * -beta + ds_dH * dHc_dr * dr0
    dV = ds_dy * -(1.0 - beta) + ds_dH * dHc_dr * dr1
    dN_de = (dN if crushed else 0.0) * -1.0
    dN_dv = (dV if crushed else 0.0) * -1.0
    if trial_N <= 0.0 and not crushed:        # at eps_N = 0 from rest: elastic
        dN_de = E if was_closed else E0
    D[0, 0], D[0, 2] = dN_de, dN_dv
    if sliding:
        slope = _sign(trial_T) * (dbs if sbs > 0.0 else 0.0)
        D[1, 0], D[1, 2] = slope * dN_de, slope * dN_dv
    else:
        D[1, 1] = dtrial
    return sN, sT, yielded, slip


@njit(cache=True)
def evaluate_points(c, tangent, frozen, elastic, contact, pts, sigma_t, H_t, platen,
                    shear_free, unilateral, mu, eN, eT, eV, o_eN, o_eT, o_sN, o_sT, o_eNmax,
                    o_eTmax, o_yield, o_slip, sN_out, sT_out, eNmax_out, eTmax_out,
                    yield_out, slip_out, D):  # pragma: no cover - compiled
    """model.evaluate: the law at every point (``elastic``: (22)-(23) only), platen points
    elastic (their history the law's, as model.evaluate keeps it), then the contact laws
    (contact.platen_contact: ``unilateral`` points carry no tension, where ``mu`` is finite
    Coulomb friction from the committed shear), shear-free points without shear, the
    tangent's floor (codes: TANGENTS). The model's per-point arrays (sigma_t ... mu) are
    read at ``pts[i]``, the strains and states at i; ``contact`` false: no contact laws
    (unilateral and mu are not read)."""
    E0, ET = c[0], c[16]
    Dt = np.zeros((2, 3))
    scratch = np.zeros((2, 3))
    for i in range(eN.shape[0]):
        k = pts[i]
        Di = D[i] if tangent != 0 else scratch
        eNmax, eTmax, yld, slip = o_eNmax[i], o_eTmax[i], o_yield[i], o_slip[i]
        if elastic:
            sN, sT = E0 * eN[i], ET * eT[i]                                  # (22), (23)
            if tangent != 0:
                Di[:, :] = 0.0
                Di[0, 0], Di[1, 1] = E0, ET
        elif eN[i] > 0.0:
            law = 0 if tangent == 3 else tangent
            if tangent != 0:
                Di[:, :] = 0.0
            sN, sT, eNmax, eTmax, slip = _tension_point(
                c, law, frozen, sigma_t[k], H_t[k], eN[i], eT[i], o_eN[i], o_eT[i], o_sN[i],
                o_sT[i], o_eNmax[i], o_eTmax[i], o_slip[i], Di)
        else:
            law = 1 if tangent == 3 else tangent
            sN, sT, yld, slip = _compression_point(
                c, law, frozen, sigma_t[k], H_t[k], eN[i], eT[i], eV[i], o_eN[i], o_eT[i],
                o_sN[i], o_sT[i], o_eNmax[i], o_eTmax[i], o_yield[i], o_slip[i], Di, Dt)
        if platen[k] and not elastic:
            sN, sT = E0 * eN[i], ET * eT[i]
            if tangent != 0:
                Di[:, :] = 0.0
                Di[0, 0], Di[1, 1] = E0, ET
        if contact and not elastic and unilateral[k] and eN[i] > 0.0:
            sN, sT = 0.0, 0.0
            if tangent != 0:
                Di[:, :] = 0.0
        elif contact and not elastic and not math.isnan(mu[k]):
            trial = o_sT[i] + ET * (eT[i] - o_eT[i])
            pressed = sN < 0.0
            limit = mu[k] * (-sN if pressed else 0.0)
            if abs(trial) > limit:      # (at rest, trial = limit = 0: sticking)
                sT = _sign(trial) * limit
                if tangent != 0:
                    dN = Di[0, 0] if pressed else 0.0
                    Di[1, :] = 0.0
                    Di[1, 0] = -mu[k] * _sign(trial) * dN
            else:
                sT = trial
        if shear_free[k]:
            sT = 0.0
            if tangent != 0:
                Di[1, :] = 0.0
        if tangent != 0 and not elastic:
            Di[0, 0] += c[17]
            Di[1, 1] += c[18]
        sN_out[i], sT_out[i] = sN, sT
        eNmax_out[i], eTmax_out[i], yield_out[i], slip_out[i] = eNmax, eTmax, yld, slip


@njit(cache=True)
def path_work(c, elastic, contact, pts, sigma_t, H_t, platen, shear_free, unilateral, mu,
              e0N, e0T, e0V, e1N, e1T, e1V, o_eN, o_eT, o_sN, o_sT, o_eNmax, o_eTmax,
              o_yield, o_slip, w, substeps, work):  # pragma: no cover - compiled
    """energy.account_path's facet work: the law (evaluate_points, without a tangent) from
    the committed state o_* along the straight strain path e0 -> e1 in ``substeps``
    increments, the trapezoid of each point's stresses over each increment summed into
    ``work`` (N mm per mm), as numpy's loop over the increments had them."""
    n = e0N.shape[0]
    eN, eT, eV = np.empty(n), np.empty(n), np.empty(n)
    sN, sT = o_sN.copy(), o_sT.copy()
    pN, pT = o_eN.copy(), o_eT.copy()
    eNmax, eTmax, yld, slip = o_eNmax.copy(), o_eTmax.copy(), o_yield.copy(), o_slip.copy()
    newN, newT, nNmax, nTmax = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    nyld, nslip = np.empty(n, np.bool_), np.empty(n)
    D = np.empty((0, 2, 3))
    for k in range(1, substeps + 1):
        t = k / substeps
        for i in range(n):
            eN[i] = e0N[i] + t * (e1N[i] - e0N[i])
            eT[i] = e0T[i] + t * (e1T[i] - e0T[i])
            eV[i] = e0V[i] + t * (e1V[i] - e0V[i])
        evaluate_points(c, 0, False, elastic, contact, pts, sigma_t, H_t, platen, shear_free,
                        unilateral, mu, eN, eT, eV, pN, pT, sN, sT, eNmax, eTmax, yld, slip,
                        newN, newT, nNmax, nTmax, nyld, nslip, D)
        for i in range(n):
            work[i] += w[i] * 0.5 * ((sN[i] + newN[i]) * (eN[i] - pN[i])
                                     + (sT[i] + newT[i]) * (eT[i] - pT[i]))
            pN[i], pT[i], sN[i], sT[i] = eN[i], eT[i], newN[i], newT[i]
            eNmax[i], eTmax[i], yld[i], slip[i] = nNmax[i], nTmax[i], nyld[i], nslip[i]


@njit(cache=True)
def tension_secants(c, pts, it, sigma_t, H_t, st_eN, st_eT, st_sN, st_sT, st_eNmax,
                    st_eTmax, st_slip, old_eN, old_eT, S, s0):  # pragma: no cover - compiled
    """implex_law.linear_law's stiffness at the points ``it`` in tension at e* (their law's
    state ``st_*``, the committed ``old_*``): on the softening boundary the secant
    k = sigma / eps (and s0 the secant's stress at the committed strain), inside it with a
    stress E0, at an open gap the secant to the boundary, closed by the k_t rule nothing;
    each plus the tangent's floor. Writes S[i] and s0[i] there."""
    E0, a, n_t, k_t = c[0], c[1], c[4], c[5]
    sa = math.sqrt(a)
    for j in range(it.shape[0]):
        i = it[j]
        k = pts[i]
        eN = st_eN[i]
        eT = st_eT[i] - st_slip[i]
        s_eff = math.sqrt(st_sN[i]**2 + st_sT[i]**2 / a)
        e_eff = math.sqrt(eN**2 + a * eT**2)
        omega = math.atan2(eN, sa * abs(eT))                                  # (18)
        eps_max = math.sqrt(st_eNmax[i]**2 + a * st_eTmax[i]**2)
        s, co = math.sin(omega), math.cos(omega)                             # (29)
        sig0 = 2.0 * sigma_t[k] / (s + math.sqrt(s * s + 4.0 * c[19] * co * co))
        x = 2.0 * omega / math.pi
        H = H_t[k] * (x if c[22] > 0.0 else x**n_t)                            # (30)
        over = eps_max - sig0 / E0
        sbt = sig0 * math.exp(-H * (over if over > 0.0 else 0.0) / sig0)     # (27)
        closed = e_eff <= k_t * (eps_max - sbt / E0)
        live = (not closed) and sbt > 0.0 and e_eff > 1e-14
        soft = live and s_eff >= (1 - 1e-6) * sbt
        kk = 0.0
        if soft:
            kk = s_eff / e_eff
        elif live and s_eff > 0.0:
            kk = E0
        elif live:
            kk = min(E0, sbt / e_eff)
        S[i, :, :] = 0.0
        S[i, 0, 0] = kk + c[17]
        S[i, 1, 1] = a * (kk + c[17])
        if soft:
            s0[i, 0] = kk * old_eN[i]
            s0[i, 1] = a * kk * (old_eT[i] - st_slip[i])
