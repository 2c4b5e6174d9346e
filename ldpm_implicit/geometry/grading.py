"""Grading curve to particles: paper section 3-1, eq (3)-(10).

3D grading to 2D areas (the paper leaves it [open]): the mass fractions passing each sieve are
taken as **area fractions of the section** (the direct transfer; for a random section the
aggregate area fraction equals the volume fraction, and we apply the same ratio per size
interval). A stereological conversion (Walraven) would shift area to the finer intervals; it is
not used. The aggregate area A_agg = fraction x specimen area is shared among the intervals
[D_k, D_k+1] in proportion to P(D_k+1) - P(D_k), normalised over [d_min, d_max].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .inputs import Aggregates, Distribution
from .superellipse import minor_radius_from_area


@dataclass(frozen=True)
class ParticleSet:
    """Generated (not yet placed) particles, coarse to fine.

    a, b: minor and major semi-axes (mm, unenlarged); m: exponent; interval: sieve interval
    index (0 = finest); target_area / generated_area: per interval (mm^2).
    """

    a: np.ndarray
    b: np.ndarray
    m: np.ndarray
    interval: np.ndarray
    sieves: np.ndarray
    target_area: np.ndarray
    generated_area: np.ndarray


def interval_areas(agg: Aggregates, specimen_area: float) -> np.ndarray:
    """Target aggregate area (mm^2) of each sieve interval, finest first."""
    passing = np.asarray(agg.grading.passing, dtype=float)
    share = np.diff(passing) / (passing[-1] - passing[0])
    return agg.fraction * specimen_area * share


def draw_shifted_gamma(rng: np.random.Generator, dist: Distribution, n: int) -> np.ndarray:
    """Eq (5)-(10): y = 1 + x, x ~ Gamma(alpha = mu_x^2/S^2, beta = S^2/mu_x), mu_x = mu_y - 1."""
    if dist.std == 0.0:
        return np.full(n, dist.mean)
    mu_x = dist.mean - 1.0
    shape = mu_x**2 / dist.std**2      # (6)
    scale = dist.std**2 / mu_x         # (7)
    return 1.0 + rng.gamma(shape, scale, size=n)   # (8)


def generate_particles(agg: Aggregates, specimen_area: float,
                       rng: np.random.Generator) -> ParticleSet:
    """Paper section 3-1: coarse to fine, with carry-over of each interval's remainder.

    In each interval: draw b/a and m, then an area uniformly between the areas of circles of
    the interval's sieve sizes (eq 3), and a from eq (4). A draw larger than what remains is cut
    to the remainder (still >= the interval's smallest area), so an interval never exceeds its
    target; a remainder smaller than the interval's smallest particle moves to the next finer
    interval; the finest interval's last remainder (< one smallest particle) is dropped.
    """
    sieves = np.asarray(agg.grading.sieves, dtype=float)
    target = interval_areas(agg, specimen_area)
    n_int = len(target)
    a_all, b_all, m_all, k_all = [], [], [], []
    generated = np.zeros(n_int)
    carry = 0.0
    for k in range(n_int - 1, -1, -1):
        remaining = target[k] + carry
        a_lo, a_hi = np.pi * sieves[k] ** 2 / 4.0, np.pi * sieves[k + 1] ** 2 / 4.0
        areas = []
        while remaining >= a_lo:
            # Draw in batches to keep the number of generator calls small.
            n_batch = max(1, int(remaining / (0.5 * (a_lo + a_hi))) + 1)
            drawn = a_lo + rng.random(n_batch) * (a_hi - a_lo)            # (3)
            for area_k in drawn:
                if remaining < a_lo:
                    break
                area_k = min(area_k, remaining)
                areas.append(area_k)
                remaining -= area_k
        areas = np.asarray(areas)
        r = draw_shifted_gamma(rng, agg.elongation, len(areas))
        m = draw_shifted_gamma(rng, agg.exponent, len(areas))
        a = minor_radius_from_area(areas, r, m)                             # (4)
        a_all.append(a)
        b_all.append(a * r)
        m_all.append(m)
        k_all.append(np.full(len(areas), k))
        generated[k] = areas.sum()
        carry = remaining
    cat = np.concatenate
    return ParticleSet(cat(a_all), cat(b_all), cat(m_all), cat(k_all).astype(int), sieves,
                       target, generated)
