"""Compiled kernels (numba) where numpy was measured to be the bottleneck.

The tangent's element matrices K_e = w B^T (D_2x2 B + D_V G) (p, 6, 6) and their sum into the
matrix's CSR slots took 0.99 ms in numpy on the paper specimen (3184 points: two batched
matmuls on axes of 2 and 6, a bincount over 115 000 entries), about 15 % of an IMPL-EX run
to 20 % post-peak, done once per factorization; this loop takes 0.17 ms
(benchmarks/bench_assembly.py, docs/benchmarks.md). Compiled once and cached on disk
(``cache=True``): the first process compiles it (~1.3 s), the next ones load it (~0.2 s).
The strains, the internal force and the energy sums' per-point terms are here too (each
numpy's sums in numpy's order); the facet law's loops are law_kernel.py's.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def tangent_values(D, B, G, wBt, slot, n_slots):  # pragma: no cover - compiled
    """The CSR values sum_p of w_p B_p^T (D_p[:, :2] B_p + D_p[:, 2] G_p) (p points; D
    (p, 2, 3), B (p, 2, 6), G (p, 6), wBt = w B^T (p, 6, 2)), entry (i, j) of point p added
    to slot[36 p + 6 i + j]; slot == n_slots (a prescribed row or column) is dropped."""
    out = np.zeros(n_slots + 1)
    M = np.empty((2, 6))
    for p in range(D.shape[0]):
        for a in range(2):
            for j in range(6):
                M[a, j] = (D[p, a, 0] * B[p, 0, j] + D[p, a, 1] * B[p, 1, j]
                           + D[p, a, 2] * G[p, j])
        k = 36 * p
        for i in range(6):
            w0 = wBt[p, i, 0]
            w1 = wBt[p, i, 1]
            for j in range(6):
                out[slot[k]] += w0 * M[0, j] + w1 * M[1, j]
                k += 1
    return out[:n_slots]


@njit(cache=True)
def strains_into(B, G, dofs, q, eN, eT, eV):  # pragma: no cover - compiled
    """kinematics.point_strains into eN, eT, eV (Assembler.strains: 0.02 ms against 0.36
    in numpy on the paper specimen)."""
    for p in range(B.shape[0]):
        a = b = v = 0.0
        for j in range(6):
            x = q[dofs[p, j]]
            a += B[p, 0, j] * x
            b += B[p, 1, j] * x
            v += G[p, j] * x
        eN[p], eT[p], eV[p] = a, b, v


@njit(cache=True)
def force_into(B, dofs, w, sN, sT, f):  # pragma: no cover - compiled
    """Assembler.internal_force on one rank into f (zeroed here)."""
    f[:] = 0.0
    for p in range(B.shape[0]):
        n, t = w[p] * sN[p], w[p] * sT[p]
        for j in range(6):
            f[dofs[p, j]] += B[p, 0, j] * n + B[p, 1, j] * t


@njit(cache=True)
def book_step(w, E0, Ed, ET, old_eN, old_eT, old_sN, old_sT, eN, eT, sN, sT, yielded,
              stored_old, stored, tension, compression):  # pragma: no cover - compiled
    """energy.account's per-point terms of one step: each point's trapezoid work less its
    change of stored energy (energy.elastic_energy, into ``stored``), added to its tension
    (eps_N > 0) or compression dissipation."""
    for i in range(w.shape[0]):
        work = w[i] * 0.5 * ((old_sN[i] + sN[i]) * (eN[i] - old_eN[i])
                             + (old_sT[i] + sT[i]) * (eT[i] - old_eT[i]))
        EN = Ed if (yielded[i] and eN[i] <= 0.0) else E0
        stored[i] = 0.5 * w[i] * (sN[i] ** 2 / EN + sT[i] ** 2 / ET)
        d = work - (stored[i] - stored_old[i])
        if eN[i] > 0.0:
            tension[i] += d
        else:
            compression[i] += d


@njit(cache=True)
def stored_into(w, E0, Ed, ET, eN, sN, sT, yielded, out):  # pragma: no cover - compiled
    """energy.elastic_energy's per-point stored energy into ``out``, as book_step has it
    (numpy's 0.04 ms a call: ~900 calls a speed run)."""
    for i in range(w.shape[0]):
        EN = Ed if (yielded[i] and eN[i] <= 0.0) else E0
        out[i] = 0.5 * w[i] * (sN[i] ** 2 / EN + sT[i] ** 2 / ET)


@njit(cache=True)
def floor_diagonals(S, inner, least_N, least_T):  # pragma: no cover - compiled
    """implex_law.linear_law's least stiffness: S[i, 0, 0] and S[i, 1, 1] raised to least_N
    and least_T at the ``inner`` points, as np.maximum(..., where=inner) (a NaN stays)."""
    for i in range(S.shape[0]):
        if inner[i]:
            if S[i, 0, 0] < least_N:
                S[i, 0, 0] = least_N
            if S[i, 1, 1] < least_T:
                S[i, 1, 1] = least_T


@njit(cache=True)
def extrapolate_into(e, d, dp, steady, r, growth, out):  # pragma: no cover - compiled
    """implex_law.extrapolated's sum for one strain component (e_n, its last two increments
    d and dp, ``steady``: the points whose increments point the same way) into ``out``:
    numpy's operations in numpy's order, 0.37 ms of numpy a call on the paper specimen."""
    half = r * (1 + r) / 2
    for i in range(e.shape[0]):
        step = r * d[i]
        if growth > 0.0:
            cap = abs(step) * growth
            grown = 0.0
            if abs(d[i]) > abs(dp[i]):
                grown = min(max((d[i] - dp[i]) * half, -cap), cap)
            step = step + grown
        out[i] = e[i] + (step if steady[i] else 0.0)
