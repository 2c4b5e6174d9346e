"""Contact of the specimen with a rigid platen or bearing, at each computational point of a
platen facet (the facet's strain is the gap's change over the distance to the platen):

- normal: elastic (E0) in compression; where ``unilateral``, no stress once the facet opens
  (a support or a load plate carries no tension);
- shear: elastic (bonded), zero (frictionless: Model.shear_free), or Coulomb with the
  coefficient mu: it sticks with the elastic shear modulus alpha E0 until |sigma_T| reaches
  mu |sigma_N| and then slides at that stress (a return map from the committed state). The
  energy sums book the slip's work as dissipation (work less the change of the stored
  sigma^2 / 2C), so a frictional platen's energy is in the run's balance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .facet_law import FacetState
from .params import FacetParams


@dataclass(frozen=True)
class PlatenContact:
    """Per computational point (P,): ``unilateral`` (bool: no tension across it) and ``mu``
    (the Coulomb coefficient, 0 <= mu; NaN where the shear is not frictional)."""

    unilateral: np.ndarray
    mu: np.ndarray


def platen_contact(p: FacetParams, contact: PlatenContact, points: np.ndarray, eps_N, eps_T,
                   old: FacetState, sigma_N, sigma_T, D):
    """(sigma_N, sigma_T, tangent) at ``points`` with the contact laws applied to the elastic
    platen stresses given (copies where changed); ``old``: the committed state there."""
    unilateral, mu = contact.unilateral[points], contact.mu[points]
    coulomb = np.isfinite(mu)
    if not (np.any(unilateral) or np.any(coulomb)):
        return sigma_N, sigma_T, D
    sN, sT = sigma_N.copy(), sigma_T.copy()
    D = None if D is None else D.copy()
    opened = unilateral & (eps_N > 0)
    sN[opened], sT[opened] = 0.0, 0.0
    if D is not None:
        D[opened] = 0.0
    k = np.flatnonzero(coulomb & ~opened)
    if k.size:
        trial = old.sigma_T[k] + p.alpha * p.E0 * (eps_T[k] - old.eps_T[k])
        pressed = sN[k] < 0
        limit = mu[k] * np.where(pressed, -sN[k], 0.0)
        slides = np.abs(trial) > limit         # (at rest, trial = limit = 0: sticking)
        direction = np.sign(trial)
        sT[k] = np.where(slides, direction * limit, trial)
        if D is not None:
            s = k[slides]
            dN = np.where(pressed[slides], D[s, 0, 0], 0.0)   # d sigma_N / d eps_N
            D[s, 1, :] = 0.0
            D[s, 1, 0] = -mu[s] * direction[slides] * dN
    return sN, sT, D
