"""Paths through the facet law for the tests."""

import numpy as np

from ldpm_implicit.mechanics.facet_law import FacetState, facet_response, tension_constants
from ldpm_implicit.mechanics.params import FacetParams


def run_path(p: FacetParams, length: float, eN, eT=None, eV=None):
    """One facet along a strain path, each step committed. Returns sigma_N, sigma_T arrays."""
    eN = np.asarray(eN, dtype=float)
    eT = np.zeros_like(eN) if eT is None else np.asarray(eT, dtype=float)
    eV = np.zeros_like(eN) if eV is None else np.asarray(eV, dtype=float)
    c = tension_constants(p, np.array([length]))
    state = FacetState.virgin(1)
    sN, sT = np.zeros(len(eN)), np.zeros(len(eN))
    for k in range(len(eN)):
        r = facet_response(p, c, eN[k:k + 1], eT[k:k + 1], eV[k:k + 1], state, tangent="none")
        state = r.state
        sN[k], sT[k] = r.sigma_N[0], r.sigma_T[0]
    return sN, sT


def random_states(p: FacetParams, n: int, seed: int = 0, steps: int = 6):
    """n points with random strain histories (tension, shear, compression mixed)."""
    rng = np.random.default_rng(seed)
    length = rng.uniform(2.0, 20.0, n)
    c = tension_constants(p, length)
    state = FacetState.virgin(n)
    scale = np.array([4e-4, 4e-4, 3e-3])
    kind = rng.integers(0, 4, n)      # 0: tensile, 1: mixed, 2: compressive, 3: sliding
    sign = np.where(kind == 0, 1.0, np.where(kind >= 2, -1.0, rng.choice([-1.0, 1.0], n)))
    amp = rng.uniform(0.2, 1.0, n)
    for k in range(1, steps + 1):
        f = k / steps * amp
        eN = sign * f * scale[0] * rng.uniform(0.5, 1.5, n) * np.where(kind == 2, 20, 1)
        eN = np.where(kind == 3, -f * 2e-4, eN)
        eT = f * scale[1] * rng.uniform(-1.5, 1.5, n) * np.where(kind == 3, 8.0, 1.0)
        eV = np.where(kind == 2, eN * rng.uniform(0.3, 1.0, n), 0.1 * eN)
        state = facet_response(p, c, eN, eT, eV, state, tangent="none").state
    return c, state, (eN, eT, eV), rng


def trapezoid(y, x):
    """The trapezoidal rule (np.trapz is gone in numpy 2, np.trapezoid absent before it)."""
    y, x = np.asarray(y), np.asarray(x)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))
