"""The facet law's stress update compiled (numba), for the explicit step.

An explicit step needs the stresses and the new history at every point and no tangent; in
numpy that is ~200 array operations over 3 184 points on the paper specimen (1.3 ms, most of
it the operations' own overhead: the arrays are short), twice the rest of the step. These
loops are ``facet_law.facet_response(..., tangent="none")`` point by point, with
``model.evaluate``'s platen handling (platen points elastic, frictionless ones without shear),
and the step's energy terms: the trapezoid work of each point and its stored energy.
The numpy law stays the definition: tests/test_law_kernel.py drives both through random
histories of tension, compression, unloading and crossing eps_N = 0 and asserts that they
agree to rounding; the equation numbers below are facet_law.py's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .facet_law import TINY_STRAIN


def law_constants(p) -> np.ndarray:
    """FacetParams as the array the kernel reads (its order is ``_unpack``'s)."""
    return np.array([p.E0, p.alpha, p.sigma_s, p.r_st, p.n_t, p.k_t, p.sigma_c0, p.kappa_c0,
                     p.beta, p.Hc0_ratio, p.kappa_c1, p.kappa_c2, p.Ed_ratio, p.mu_0, p.mu_inf,
                     p.sigma_N0])


@njit(cache=True, inline="always")
def _tension_point(c, sigma_t, H_t, eN, eT_total, oeN, oeT, osN, osT, oeNmax, oeTmax, oslip):
    """(17)-(20), (26)-(31) at one point from its committed state: (sN, sT, eN_max, eT_max,
    slip)."""
    E0, a, ss, r_st, n_t, k_t = c[0], c[1], c[2], c[3], c[4], c[5]
    was_open = oeN > 0.0
    t_raw = osT + a * E0 * (eT_total - oeT)
    t0 = min(max(t_raw, -ss), ss)
    slip = oslip if was_open else eT_total - t0 / (a * E0)
    eT = eT_total - slip
    eps = math.sqrt(eN * eN + a * eT * eT)                                  # (17)
    aT = abs(eT)
    omega = math.atan2(eN, math.sqrt(a) * aT)                                # (18)
    eN_max = eN if eN > oeNmax else oeNmax                                   # (28)
    eT_max = aT if aT > oeTmax else oeTmax
    eps_max = math.sqrt(eN_max * eN_max + a * eT_max * eT_max)
    k = a / r_st**2                                                          # (29)
    s, co = math.sin(omega), math.cos(omega)
    s0 = 2.0 * sigma_t / (s + math.sqrt(s * s + 4.0 * k * co * co))
    H = H_t * (2.0 * omega / math.pi) ** n_t                                 # (30)
    over = eps_max - s0 / E0
    sbt = s0 * math.exp(-H * (over if over > 0.0 else 0.0) / s0)             # (27)
    threshold = k_t * (eps_max - sbt / E0)
    e_committed = math.sqrt(oeN * oeN + a * (oeT - oslip) ** 2)
    closed = eps <= threshold
    ramp = E0 * (eps - threshold)
    if (not closed) and was_open and e_committed <= threshold and ramp < sbt:
        sbt = ramp
    if closed:
        sbt = 0.0
    s_old = math.sqrt(osN * osN + osT * osT / a) if was_open else 0.0
    e_old = e_committed if was_open else 0.0
    trial = s_old + E0 * (eps - e_old)
    sigma = min(sbt, max(0.0, trial))                                        # (26)
    ratio = E0 if eps <= TINY_STRAIN else sigma / eps
    return ratio * eN, ratio * a * eT, eN_max, eT_max, slip                  # (19), (20)


@njit(cache=True, inline="always")
def _compression_point(c, sigma_t, H_t, eN, eT, eV, oeN, oeT, osN, osT, oeNmax, oeTmax,
                       oyield, oslip):
    """(32)-(42) at one point from its committed state: (sN, sT, yielded, slip)."""
    E0, a, sc0, kc0, beta = c[0], c[1], c[6], c[7], c[8]
    Hc0_ratio, kc1, kc2, Ed_ratio = c[9], c[10], c[11], c[12]
    mu_0, mu_inf, sN0, ss = c[13], c[14], c[15], c[2]
    eps_c0 = sc0 / E0                                                        # (35)
    eps_c1 = kc0 * eps_c0                                                    # (37)
    eps_D = eN - eV
    y = -(eV + beta * eps_D)                                                 # (34)
    g = 1e-2 * eps_c0
    v = eV if eV < -g else -g
    r = eps_D / v
    Hc = Hc0_ratio * E0 / (1.0 + kc2 * max(r - kc1, 0.0))                    # (38)
    sc1 = sc0 + (eps_c1 - eps_c0) * Hc                                       # (39)
    if y <= eps_c1:                                                          # (33)
        sbc = sc0 + max(y - eps_c0, 0.0) * Hc
    else:
        sbc = sc1 * math.exp(min((y - eps_c1) * Hc / sc1, 500.0))
    was_closed = oeN <= 0.0
    E = Ed_ratio * E0 if oyield else E0
    trial_N = osN + E * (eN - oeN) if was_closed else E0 * eN
    yielded = oyield or trial_N < -sbc
    sN = max(-sbc, min(0.0, trial_N))                                        # (32)
    ET = a * E0
    if was_closed:
        trial_T = osT + ET * (eT - oeT)                                      # (40)
    else:   # from the tensile branch's shear at eps_N = 0 (continuous across it)
        trial_T = _tension_point(c, sigma_t, H_t, 0.0, eT, oeN, oeT, osN, osT, oeNmax,
                                 oeTmax, oslip)[1]
    sbs = max(ss + (mu_0 - mu_inf) * sN0 * (1.0 - math.exp(sN / sN0)) - mu_inf * sN,
              0.0)                                                           # (42)
    sT = math.copysign(sbs, trial_T) if abs(trial_T) > sbs else trial_T     # (41)
    return sN, sT, yielded, eT - sT / ET


@njit(cache=True, inline="always")
def _stored_modulus(c, yielded, eN):
    """The normal modulus of the stored energy (energy.elastic_energy): E_d once yielded and
    closed, else E0."""
    return c[12] * c[0] if (yielded and eN <= 0.0) else c[0]


@njit(cache=True)
def stress_update(c, sigma_t, H_t, eN, eT, eV, old_eN, old_eT, old_sN, old_sT, old_eNmax,
                  old_eTmax, old_yield, old_slip, platen, shear_free, elastic, w,
                  out_sN, out_sT, out_eNmax, out_eTmax, out_yield, out_slip, work,
                  stored):  # pragma: no cover - compiled
    """The law at every point (``elastic``: (22)-(23) only), platen points elastic (their
    history still the law's, as model.evaluate keeps it), shear-free points without shear.
    Writes the new stresses and history into ``out_*``, each point's trapezoid work
    w (s_old + s_new) . d eps / 2 into ``work`` and its stored energy into ``stored``."""
    E0, a = c[0], c[1]
    ET = a * E0
    for i in range(eN.shape[0]):
        eNmax, eTmax, yld, slip = old_eNmax[i], old_eTmax[i], old_yield[i], old_slip[i]
        if elastic:
            sN, sT = E0 * eN[i], ET * eT[i]
        elif eN[i] > 0.0:
            sN, sT, eNmax, eTmax, slip = _tension_point(
                c, sigma_t[i], H_t[i], eN[i], eT[i], old_eN[i], old_eT[i], old_sN[i],
                old_sT[i], old_eNmax[i], old_eTmax[i], old_slip[i])
        else:
            sN, sT, yld, slip = _compression_point(
                c, sigma_t[i], H_t[i], eN[i], eT[i], eV[i], old_eN[i], old_eT[i], old_sN[i],
                old_sT[i], old_eNmax[i], old_eTmax[i], old_yield[i], old_slip[i])
        if platen[i] and not elastic:
            sN, sT = E0 * eN[i], ET * eT[i]
        if shear_free[i]:
            sT = 0.0
        out_sN[i], out_sT[i] = sN, sT
        out_eNmax[i], out_eTmax[i], out_yield[i], out_slip[i] = eNmax, eTmax, yld, slip
        work[i] = w[i] * 0.5 * ((old_sN[i] + sN) * (eN[i] - old_eN[i])
                                + (old_sT[i] + sT) * (eT[i] - old_eT[i]))
        EN = _stored_modulus(c, yld, eN[i])
        stored[i] = 0.5 * w[i] * (sN * sN / EN + sT * sT / ET)


@njit(cache=True)
def strains(B, G, dofs, q, eN, eT, eV):  # pragma: no cover - compiled
    """kinematics.point_strains into eN, eT, eV."""
    for p in range(B.shape[0]):
        a = b = v = 0.0
        for j in range(6):
            x = q[dofs[p, j]]
            a += B[p, 0, j] * x
            b += B[p, 1, j] * x
            v += G[p, j] * x
        eN[p], eT[p], eV[p] = a, b, v


@njit(cache=True)
def internal_force(B, dofs, w, sN, sT, f):  # pragma: no cover - compiled
    """Assembler.internal_force on one rank into f (zeroed here)."""
    f[:] = 0.0
    for p in range(B.shape[0]):
        n, t = w[p] * sN[p], w[p] * sT[p]
        for j in range(6):
            f[dofs[p, j]] += B[p, 0, j] * n + B[p, 1, j] * t


class CompiledLaw:
    """``respond(system, q, "none")`` and the step's energy terms for one-rank models without
    contact laws (``supports``), on buffers allocated once."""

    def __init__(self, model, assembler):
        if not self.supports(model, assembler):
            raise ValueError("the compiled law needs one rank and no contact platens")
        self.model, self.asm = model, assembler
        self.c = law_constants(model.params)
        self.B, self.G, self.dofs, self.w = assembler._B, assembler._G, assembler._dofs, \
            assembler._w
        self.sigma_t, self.H_t = model.const.sigma_t, model.const.H_t
        self.platen, self.shear_free = model.platen_point, model.shear_free
        P = len(self.w)
        self.eps = tuple(np.empty(P) for _ in range(3))
        self.f = np.empty(model.n_dofs)
        self.work, self.stored = np.empty(P), np.empty(P)

    @staticmethod
    def supports(model, assembler) -> bool:
        return assembler.size == 1 and model.contact is None

    def respond(self, q: np.ndarray, old):
        """(internal force (a copy), new FacetState) at q from the committed ``old``; the
        points' work over old -> new and their stored energy are left in ``work`` and
        ``stored``."""
        from .facet_law import FacetState

        eN, eT, eV = self.eps
        strains(self.B, self.G, self.dofs, q, eN, eT, eV)
        P = len(eN)
        new = FacetState(eN.copy(), eT.copy(), np.empty(P), np.empty(P), np.empty(P),
                         np.empty(P), np.empty(P, bool), np.empty(P))
        stress_update(self.c, self.sigma_t, self.H_t, eN, eT, eV, old.eps_N, old.eps_T,
                      old.sigma_N, old.sigma_T, old.eps_N_max, old.eps_T_max, old.yielded,
                      old.eps_T_slip, self.platen, self.shear_free, self.model.elastic,
                      self.w, new.sigma_N, new.sigma_T, new.eps_N_max, new.eps_T_max,
                      new.yielded, new.eps_T_slip, self.work, self.stored)
        internal_force(self.B, self.dofs, self.w, new.sigma_N, new.sigma_T, self.f)
        return self.f.copy(), new


@njit(cache=True)
def book_dissipation(work, stored_new, stored_old, eN, tension, compression):
    """energy._book_dissipation from the kernel's terms: each point's work less its change
    of stored energy, added to its tension (eps_N > 0) or compression sum."""
    for i in range(work.shape[0]):
        d = work[i] - (stored_new[i] - stored_old[i])
        if eN[i] > 0.0:
            tension[i] += d
        else:
            compression[i] += d
