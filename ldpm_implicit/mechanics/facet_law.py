"""The LDPM facet constitutive law (paper section 6, eq 17-42; Cusatis et al. 2011).

Vectorised over computational points. Signs: eps_N > 0 opens, compressive stress < 0.
``facet_response`` is a pure function: it returns the stresses, the algorithmic tangent
d(sigma_N, sigma_T)/d(eps_N, eps_T, eps_V) and the *trial* state; the caller commits the trial
state only after a converged step, so a failed attempt leaves the history untouched.

Choices where the paper is silent (docs/theory.md, "Facet law"):
- the history is incremental from the last converged step; a point whose last step was in
  tension enters compression from sigma_N = 0 at eps_N = 0 (and vice versa), so a large step
  across eps_N = 0 does not carry an open crack's strain into a compressive stress;
- the tensile law (17)-(20), (28) acts on the shear strain less the slip eps_T_slip left by
  the last step in compression, so sigma_T keeps its size *and sign* across eps_N = 0 (on
  the total eps_T a facet that slipped back under friction would flip its shear stress when
  it opens: a jump of the law that Newton cannot converge through);
- r_DV = eps_D / min(eps_V, -g), g = 1e-2 eps_c0: a compressed facet in a dilating volume counts
  as deviatoric (soft) instead of dividing by eps_V ~ 0 (eq 38 guard).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .params import FacetParams

TINY_STRAIN = 1e-14   # below this effective strain the point is treated as unstrained


@dataclass(frozen=True)
class FacetState:
    """History of each computational point at the last converged step (all arrays, length n).

    eps_N, eps_T: strains; sigma_N, sigma_T: stresses (MPa); eps_N_max, eps_T_max: history
    maxima of eps_N and |eps_T - eps_T_slip| (eq 28); yielded: compressive yield reached
    (selects E_d); eps_T_slip: inelastic shear strain eps_T - sigma_T/(alpha E0) at the last
    step in compression (the friction slip of eq 40-41, with any shear a crack had lost),
    the origin of the shear strain the tensile law sees.
    """

    eps_N: np.ndarray
    eps_T: np.ndarray
    sigma_N: np.ndarray
    sigma_T: np.ndarray
    eps_N_max: np.ndarray
    eps_T_max: np.ndarray
    yielded: np.ndarray
    eps_T_slip: np.ndarray

    @classmethod
    def virgin(cls, n: int) -> FacetState:
        z = np.zeros(n)
        return cls(z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), np.zeros(n, bool),
                   z.copy())

    def take(self, index) -> FacetState:
        return FacetState(*(getattr(self, f.name)[index] for f in fields(self)))


@dataclass(frozen=True)
class TensionConstants:
    """Per-point constants of the tensile law, from the strut length l (eq 31 with the cap)."""

    sigma_t: np.ndarray   # MPa, reduced where l > 0.99 l_t
    H_t: np.ndarray       # MPa


def tension_constants(p: FacetParams, length) -> TensionConstants:
    """H_t = 2 E0 / (l_t/l - 1)  (31). For l >= 0.99 l_t the facet would snap back: l_t is
    raised to l/0.99 and sigma_t lowered to keep G_t = l_t sigma_t^2/(2 E0), so H_t = 198 E0
    and the dissipated energy is still G_t per unit area (as the public LDPM codes do)."""
    length = np.asarray(length, dtype=float)
    capped = length > 0.99 * p.l_t
    l_t = np.where(capped, length / 0.99, p.l_t)
    sigma_t = p.sigma_t * np.sqrt(p.l_t / l_t)
    return TensionConstants(sigma_t, 2.0 * p.E0 / (l_t / length - 1.0))


@dataclass(frozen=True)
class FacetResponse:
    sigma_N: np.ndarray
    sigma_T: np.ndarray
    tangent: np.ndarray | None   # (n, 2, 3): d(sigma_N, sigma_T)/d(eps_N, eps_T, eps_V)
    state: FacetState            # trial state; commit it when the step has converged


def facet_response(p: FacetParams, const: TensionConstants, eps_N, eps_T, eps_V,
                   old: FacetState, tangent: str = "consistent",
                   elastic: bool = False, frozen_history: bool = False) -> FacetResponse:
    """Stresses at total strains (eps_N, eps_T, eps_V) from the converged state ``old``.

    tangent: "consistent" (algorithmic), "secant" (positive semi-definite, for robust
    iterations), "compression" (the consistent one at the points in compression, zero at
    those in tension: IMPL-EX's linear law sets those itself, and their tangent is half the
    law's cost) or "none". elastic=True gives sigma_N = E0 eps_N, sigma_T = alpha E0 eps_T
    (22-23).
    """
    eps_N, eps_T, eps_V = (np.asarray(v, dtype=float) for v in (eps_N, eps_T, eps_V))
    n = eps_N.shape[0]
    want = tangent != "none"
    D = np.zeros((n, 2, 3)) if want else None
    if elastic:
        sN, sT = p.E0 * eps_N, p.alpha * p.E0 * eps_T   # (22), (23)
        if want:
            D[:, 0, 0], D[:, 1, 1] = p.E0, p.alpha * p.E0
        state = replace(old, eps_N=eps_N.copy(), eps_T=eps_T.copy(), sigma_N=sN, sigma_T=sT)
        return FacetResponse(sN, sT, D, state)

    sN, sT = np.zeros(n), np.zeros(n)
    eN_max, eT_max, yielded = old.eps_N_max.copy(), old.eps_T_max.copy(), old.yielded.copy()
    slip = old.eps_T_slip.copy()
    ten = eps_N > 0.0
    it, ic = np.flatnonzero(ten), np.flatnonzero(~ten)
    in_tension = "none" if tangent == "compression" else tangent
    if it.size:
        res = _tension(p, const.sigma_t[it], const.H_t[it], eps_N[it], eps_T[it],
                       old.take(it), in_tension, frozen_history)
        sN[it], sT[it], eN_max[it], eT_max[it], slip[it] = res[:5]
        if in_tension != "none":
            D[it, :, :2] = res[5]
    if ic.size:
        res = _compression(p, const.sigma_t[ic], const.H_t[ic], eps_N[ic], eps_T[ic],
                           eps_V[ic], old.take(ic),
                           "consistent" if tangent == "compression" else tangent,
                           frozen_history)
        sN[ic], sT[ic], yielded[ic], slip[ic] = res[:4]
        if want:
            D[ic] = res[4]
    state = FacetState(eps_N.copy(), eps_T.copy(), sN, sT, eN_max, eT_max, yielded, slip)
    return FacetResponse(sN, sT, D, state)


# --------------------------------------------------------------------------- tension
def sigma_0(p: FacetParams, sigma_t, omega):
    """(29) in rationalised form, finite at cos(omega) = 0 where it equals sigma_t:
    sigma_0 = 2 sigma_t / (sin w + sqrt(sin^2 w + 4 alpha cos^2 w / r_st^2)).
    Returns sigma_0 and d sigma_0 / d omega."""
    k = p.alpha / p.r_st**2
    s, c = np.sin(omega), np.cos(omega)
    q = np.sqrt(s * s + 4.0 * k * c * c)
    s0 = 2.0 * sigma_t / (s + q)
    dq = s * c * (1.0 - 4.0 * k) / q
    return s0, -2.0 * sigma_t * (c + dq) / (s + q) ** 2


def softening_modulus(p: FacetParams, H_t, omega):
    """(30) H(omega) = H_t (2 omega / pi)^n_t, and dH/domega (0 at omega = 0)."""
    x = 2.0 * omega / np.pi
    H = H_t * x**p.n_t
    safe = np.where(x > 0.0, x, 1.0)
    dH = np.where(x > 0.0, H_t * p.n_t * safe ** (p.n_t - 1.0) * 2.0 / np.pi, 0.0)
    return H, dH


def tensile_boundary(p: FacetParams, sigma_t, H_t, omega, eps_max):
    """(27) sigma_bt = sigma_0 exp(-H <eps_max - eps_0> / sigma_0), eps_0 = sigma_0 / E0.
    Returns sigma_bt, d/d eps_max, d/d omega."""
    s0, ds0 = sigma_0(p, sigma_t, omega)
    H, dH = softening_modulus(p, H_t, omega)
    over = eps_max - s0 / p.E0
    act = over > 0.0
    z = np.where(act, over, 0.0)
    g = np.exp(-H * z / s0)
    sbt = s0 * g
    dz = np.where(act, -ds0 / p.E0, 0.0)
    dg = g * (-(dH * z + H * dz) / s0 + H * z * ds0 / s0**2)
    # at the peak itself (over = 0) the slope is the softening one: a zero tangent there
    # would make a chain of facets singular exactly at its limit point
    return sbt, np.where(over >= 0.0, -H * g, 0.0), ds0 * g + s0 * dg


def _tension(p, sigma_t, H_t, eN, eT_total, old: FacetState, tangent, frozen: bool = False):
    a = p.alpha
    was_open = old.eps_N > 0.0
    # the shear strain the law sees runs from the slip of the last step in compression; a
    # point opening in this step first slips as friction at eps_N = 0 allows
    # (|sigma_T| <= sigma_s), so it starts on the elastic line with the shear it carried
    t_raw = old.sigma_T + a * p.E0 * (eT_total - old.eps_T)
    t0 = np.clip(t_raw, -p.sigma_s, p.sigma_s)
    slip = np.where(was_open, old.eps_T_slip, eT_total - t0 / (a * p.E0))
    dslip_free = was_open | (np.abs(t_raw) < p.sigma_s)     # d eT / d eT_total = 1, else 0
    eT = eT_total - slip
    eps = np.sqrt(eN * eN + a * eT * eT)                                   # (17)
    aT = np.abs(eT)
    omega = np.arctan2(eN, np.sqrt(a) * aT)                                 # (18)
    grow_N, grow_T = eN > old.eps_N_max, aT > old.eps_T_max
    if frozen:
        grow_N = grow_T = np.zeros(eN.shape, bool)
    eN_max = np.where(grow_N, eN, old.eps_N_max)                            # (28)
    eT_max = np.where(grow_T, aT, old.eps_T_max)
    eps_max = np.sqrt(eN_max**2 + a * eT_max**2)
    sbt, dsbt_dmax, dsbt_dw = tensile_boundary(p, sigma_t, H_t, omega, eps_max)
    # k_t rule: once unloaded below k_t times the inelastic strain the boundary vanishes;
    # a switch of the stress, so with the history held it is decided on the committed
    # strain, and a point opening in the step keeps its boundary until committed (at
    # eps_N = 0+ the boundary, sigma_s in shear, continues the friction law's)
    threshold = p.k_t * (eps_max - sbt / p.E0)
    e_committed = np.sqrt(old.eps_N**2 + a * (old.eps_T - old.eps_T_slip) ** 2)
    if frozen:
        closed = was_open & (e_committed <= threshold)
        ramped = np.zeros(eN.shape, bool)
    else:
        closed = eps <= threshold
        # a point reloading from closed (committed below the threshold): above it the
        # boundary returns no faster than an elastic reload from it, so sigma is continuous
        # in eps there (a jump from 0 to sigma_bt otherwise: a chatter of reloading points
        # between two steps; docs/theory.md). Only there: capping every point's boundary so
        # weakened points whose separate maxima (28) put eps_max above eps, and explicit
        # dynamics' peak fell with the loading rate (25.6 -> 25.1 MPa, docs/benchmarks.md)
        ramp = p.E0 * (eps - threshold)
        ramped = ~closed & was_open & (e_committed <= threshold) & (ramp < sbt)
        sbt = np.where(ramped, ramp, sbt)
    sbt = np.where(closed, 0.0, sbt)
    # incremental elastic predictor in the effective stress (from zero after compression)
    s_old = np.where(was_open, np.sqrt(old.sigma_N**2 + old.sigma_T**2 / a), 0.0)
    e_old = np.where(was_open, e_committed, 0.0)
    trial = s_old + p.E0 * (eps - e_old)
    on_boundary = trial >= sbt      # at the boundary itself: the loading (softening) slope
    sigma = np.minimum(sbt, np.maximum(0.0, trial))                         # (26)
    if frozen:
        # past the held boundary: on along its secant slope k = sigma_bt / eps_max (<= E0),
        # so that the step's problem keeps a positive stiffness (no plateau mechanism);
        # committing the full law afterwards brings the stress back to the boundary (26)
        held_max = eps_max > TINY_STRAIN
        em_held = np.where(held_max, eps_max, 1.0)
        capped = ~held_max | (sbt >= p.E0 * em_held)
        k = np.where(capped, p.E0, sbt / em_held)
        sigma = np.where(on_boundary, sbt + k / p.E0 * (trial - sbt), sigma)
    safe = np.where(eps > TINY_STRAIN, eps, 1.0)
    unstrained = eps <= TINY_STRAIN
    ratio = np.where(unstrained, p.E0, sigma / safe)
    sN, sT = ratio * eN, ratio * a * eT                                     # (19), (20)
    if tangent == "none":
        return sN, sT, eN_max, eT_max, slip, None
    n = eN.size
    D = np.zeros((n, 2, 2))
    if tangent == "secant":
        D[:, 0, 0], D[:, 1, 1] = ratio, a * ratio
        return sN, sT, eN_max, eT_max, slip, D
    de = np.stack([eN / safe, a * eT / safe], axis=-1)                      # d eps / d e_i
    # d omega / d e_i
    r2 = np.where(unstrained, 1.0, eps * eps)
    sg = np.sign(eT)
    dw = np.stack([np.sqrt(a) * aT / r2, -np.sqrt(a) * eN * sg / r2], axis=-1)
    # d eps_max / d e_i: only through a maximum that grows in this step
    em = np.where(eps_max > 0.0, eps_max, 1.0)
    dmax = np.stack([np.where(grow_N, eN_max / em, 0.0),
                     np.where(grow_T, a * eT_max * sg / em, 0.0)], axis=-1)
    d_sbt = dsbt_dmax[:, None] * dmax + dsbt_dw[:, None] * dw
    d_bound = np.where(closed, 0.0, 1.0)[:, None] * d_sbt
    # the ramp E0 (eps - threshold), threshold = k_t (eps_max - sigma_bt / E0)
    d_bound = np.where(ramped[:, None], p.E0 * (de - p.k_t * dmax) + p.k_t * d_sbt, d_bound)
    elastic_branch = (trial > 0.0) & ~on_boundary
    elastic_slope = p.E0 * de
    if frozen:
        dk = np.where(capped[:, None], 0.0, d_bound / em_held[:, None])
        d_bound = (d_bound * (1.0 - k / p.E0)[:, None] + (k / p.E0)[:, None] * elastic_slope
                   + ((trial - sbt) / p.E0)[:, None] * dk)
    dsigma = np.where(on_boundary[:, None], d_bound,
                      np.where(elastic_branch[:, None], elastic_slope, 0.0))
    # sigma_N = sigma eN/eps, sigma_T = sigma a eT/eps
    direction = np.stack([eN / safe, a * eT / safe], axis=-1)              # (n, 2)
    D = direction[:, :, None] * dsigma[:, None, :]
    D[:, 0, 0] += ratio
    D[:, 1, 1] += a * ratio
    D -= ratio[:, None, None] * direction[:, :, None] * de[:, None, :]
    D[unstrained] = np.diag([p.E0, a * p.E0])
    D[:, :, 1] *= dslip_free[:, None]
    return sN, sT, eN_max, eT_max, slip, D


def tensile_damage(p: FacetParams, const: TensionConstants, state: FacetState) -> np.ndarray:
    """1 - sigma_bt / sigma_0 at the history maxima (0: intact, -> 1: fully cracked), with
    omega of the maxima: the damage measure of the crack maps."""
    omega = np.arctan2(state.eps_N_max, np.sqrt(p.alpha) * state.eps_T_max)
    eps_max = np.sqrt(state.eps_N_max**2 + p.alpha * state.eps_T_max**2)
    sbt, _, _ = tensile_boundary(p, const.sigma_t, const.H_t, omega, eps_max)
    s0, _ = sigma_0(p, const.sigma_t, omega)
    return np.clip(1.0 - sbt / s0, 0.0, 1.0)


# --------------------------------------------------------------------------- compression
def compressive_boundary(p: FacetParams, eps_N, eps_V):
    """(33)-(39): |sigma_bc| and its derivatives d/d eps_N, d/d eps_V."""
    eps_c0 = p.sigma_c0 / p.E0                                              # (35)
    eps_c1 = p.kappa_c0 * eps_c0                                            # (37)
    eps_D = eps_N - eps_V
    y = -(eps_V + p.beta * eps_D)                                           # -eps_DV (34)
    dy = (-p.beta, -(1.0 - p.beta))
    g = 1e-2 * eps_c0
    v_comp = eps_V < -g
    v = np.where(v_comp, eps_V, -g)
    r = eps_D / v                                                           # r_DV
    dr = (1.0 / v, -1.0 / v - np.where(v_comp, eps_D / v**2, 0.0))
    Hc0 = p.Hc0_ratio * p.E0
    excess = np.maximum(r - p.kappa_c1, 0.0)
    Hc = Hc0 / (1.0 + p.kappa_c2 * excess)                                  # (38)
    dHc_dr = np.where(r > p.kappa_c1, -Hc0 * p.kappa_c2 / (1.0 + p.kappa_c2 * excess) ** 2,
                      0.0)
    sc1 = p.sigma_c0 + (eps_c1 - eps_c0) * Hc                               # (39)
    lin = y <= eps_c1
    # capped exponent: beyond e^500 the boundary is irrelevant and must not overflow
    u = np.where(lin, 0.0, np.minimum((y - eps_c1) * Hc / sc1, 500.0))
    eu = np.exp(u)
    sbc = np.where(lin, p.sigma_c0 + np.maximum(y - eps_c0, 0.0) * Hc, sc1 * eu)   # (33)
    ds_dy = np.where(lin, np.where(y > eps_c0, Hc, 0.0), Hc * eu)
    du_dH = (y - eps_c1) * (sc1 - Hc * (eps_c1 - eps_c0)) / sc1**2
    ds_dH = np.where(lin, np.maximum(y - eps_c0, 0.0),
                     (eps_c1 - eps_c0) * eu + sc1 * eu * du_dH)
    dN = ds_dy * dy[0] + ds_dH * dHc_dr * dr[0]
    dV = ds_dy * dy[1] + ds_dH * dHc_dr * dr[1]
    return sbc, dN, dV


def shear_boundary(p: FacetParams, sigma_N):
    """(42) sigma_bs = sigma_s + (mu0 - mu_inf) sigma_N0 (1 - exp(sigma_N/sigma_N0))
    - mu_inf sigma_N, and d sigma_bs / d sigma_N."""
    e = np.exp(sigma_N / p.sigma_N0)
    sbs = p.sigma_s + (p.mu_0 - p.mu_inf) * p.sigma_N0 * (1.0 - e) - p.mu_inf * sigma_N
    return sbs, -(p.mu_0 - p.mu_inf) * e - p.mu_inf


def _compression(p, sigma_t, H_t, eN, eT, eV, old: FacetState, tangent,
                 frozen: bool = False):
    sbc, dbc_dN, dbc_dV = compressive_boundary(p, eN, eV)
    was_closed = old.eps_N <= 0.0
    E = np.where(old.yielded, p.Ed_ratio * p.E0, p.E0)
    trial_N = np.where(was_closed, old.sigma_N + E * (eN - old.eps_N), p.E0 * eN)
    crushed = trial_N < -sbc
    sN = np.maximum(-sbc, np.minimum(0.0, trial_N))                         # (32)
    yielded = old.yielded | crushed
    # friction (40)-(42): elastic predictor, radial return onto |sigma_T| <= sigma_bs
    ET = p.alpha * p.E0
    trial_T = old.sigma_T + ET * (eT - old.eps_T)
    dtrial = np.full(eN.shape, ET)
    opened = ~was_closed
    if np.any(opened):
        # closing from an open state: start from the tensile branch's shear at eps_N = 0,
        # so that sigma_T is continuous across eps_N = 0
        sub = old.take(opened)
        t = _tension(p, sigma_t[opened], H_t[opened], np.zeros(int(opened.sum())),
                     eT[opened], sub,
                     "consistent" if tangent != "none" else "none", frozen)
        trial_T[opened] = t[1]
        if tangent != "none":
            dtrial[opened] = t[5][:, 1, 1]
    sbs, dbs = shear_boundary(p, sN)
    sbs = np.maximum(sbs, 0.0)
    sliding = np.abs(trial_T) > sbs
    sT = np.where(sliding, np.sign(trial_T) * sbs, trial_T)
    slip = eT - sT / ET          # the tensile law's shear origin once the point opens
    if tangent == "none":
        return sN, sT, yielded, slip, None
    n = eN.size
    D = np.zeros((n, 2, 3))
    if tangent == "secant":
        D[:, 0, 0], D[:, 1, 1] = E, ET
        return sN, sT, yielded, slip, D
    elastic_N = (trial_N <= 0.0) & ~crushed   # at eps_N = 0 from rest: elastic
    dN_de = np.where(crushed, dbc_dN, 0.0) * -1.0          # sigma_N = -sigma_bc
    dN_dv = np.where(crushed, dbc_dV, 0.0) * -1.0
    dN_de = np.where(elastic_N, np.where(was_closed, E, p.E0), dN_de)
    D[:, 0, 0], D[:, 0, 2] = dN_de, dN_dv
    slope = np.sign(trial_T) * np.where(sbs > 0.0, dbs, 0.0)
    D[:, 1, 0] = np.where(sliding, slope * dN_de, 0.0)
    D[:, 1, 1] = np.where(sliding, 0.0, dtrial)
    D[:, 1, 2] = np.where(sliding, slope * dN_dv, 0.0)
    return sN, sT, yielded, slip, D
