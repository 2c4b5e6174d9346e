"""Compiled kernels (numba) where numpy was measured to be the bottleneck.

The tangent's element matrices K_e = w B^T (D_2x2 B + D_V G) (p, 6, 6) and their sum into the
matrix's CSR slots took 0.99 ms in numpy on the paper specimen (3184 points: two batched
matmuls on axes of 2 and 6, a bincount over 115 000 entries), about 15 % of an IMPL-EX run
to 20 % post-peak, done once per factorization; this loop takes 0.17 ms
(benchmarks/bench_assembly.py, docs/benchmarks.md). Compiled once and cached on disk
(``cache=True``): the first process compiles it (~1.3 s), the next ones load it (~0.2 s);
numba is imported only where a tangent is first assembled, so an explicit-dynamics run never
loads it.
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
