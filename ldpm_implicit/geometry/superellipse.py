"""Super-ellipse aggregates, eq (1), (4), (11), (12).

Convention (the paper's eq 11 leaves it [open]): a particle has minor semi-axis ``a``, major
semi-axis ``b`` (b >= a), exponent ``m >= 1`` and ``angle`` = the angle of its major axis from
+x (radians). In local coordinates (x' along the major axis, y' along the minor one)

    |x'/b|^m + |y'/a|^m = 1,   x' = d.(cos angle, sin angle),  y' = d.(-sin angle, cos angle)

with d the offset from the centre. This is eq (11) with the paper's lambda = pi/2 - angle;
tests check that the farthest boundary point lies along ``angle``.
Every function is vectorised over particles (leading axis) and points.
"""

from __future__ import annotations

import numpy as np
from scipy.special import gammaln


def area(a, b, m):
    """Eq (4): A = 4ab Gamma(1+1/m)^2 / Gamma(1+2/m) (m = 2 gives pi a b)."""
    m = np.asarray(m, dtype=float)
    return 4.0 * np.asarray(a) * np.asarray(b) * np.exp(
        2.0 * gammaln(1.0 + 1.0 / m) - gammaln(1.0 + 2.0 / m))


def minor_radius_from_area(area_mm2, elongation, m):
    """Invert eq (4) for a, given A, b/a and m."""
    unit = area(1.0, np.asarray(elongation, dtype=float), m)
    return np.sqrt(np.asarray(area_mm2) / unit)


def to_local(points, x, y, angle):
    """Points (..., P, 2) in global coordinates to each particle's local (x', y')."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    dx = points[..., 0] - np.asarray(x)[..., None]
    dy = points[..., 1] - np.asarray(y)[..., None]
    return c * dx + s * dy, -s * dx + c * dy


def implicit(points, x, y, a, b, m, angle):
    """Eq (12): F = |x'/b|^m + |y'/a|^m; F <= 1 inside, > 1 outside.

    ``points`` has shape (N, P, 2) against N particles (or (P, 2) with scalars).
    """
    xl, yl = to_local(np.asarray(points, dtype=float), np.asarray(x), np.asarray(y),
                      np.asarray(angle, dtype=float))
    m = np.asarray(m, dtype=float)[..., None]
    return (np.abs(xl / np.asarray(b)[..., None]) ** m
            + np.abs(yl / np.asarray(a)[..., None]) ** m)


def inside(points, x, y, a, b, m, angle):
    """Eq (12) as a test, F <= 1, evaluating the powers only inside the local bounding box.

    Same shapes as :func:`implicit`; far cheaper when most points are clearly outside.
    """
    xl, yl = to_local(np.asarray(points, dtype=float), np.asarray(x), np.asarray(y),
                      np.asarray(angle, dtype=float))
    shape = xl.shape
    bb = np.broadcast_to(np.asarray(b, dtype=float)[..., None], shape)
    aa = np.broadcast_to(np.asarray(a, dtype=float)[..., None], shape)
    mm = np.broadcast_to(np.asarray(m, dtype=float)[..., None], shape)
    out = np.zeros(shape, dtype=bool)
    box = (np.abs(xl) <= bb) & (np.abs(yl) <= aa)
    if box.any():
        u, v, e = np.abs(xl[box] / bb[box]), np.abs(yl[box] / aa[box]), mm[box]
        out[box] = u**e + v**e <= 1.0
    return out


def local_boundary(a, b, m, n: int, oversample: int = 8):
    """n boundary points per particle, evenly spaced in arc length, local coordinates.

    Returns an array (N, n, 2). The standard parametrisation crowds points near the vertices
    for m < 2 and near the flat sides' ends for large m; resampling by arc length gives the
    "evenly placed" points of the paper's overlap test.
    """
    a, b, m = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (a, b, m))
    k = n * oversample
    t = np.linspace(0.0, 2.0 * np.pi, k + 1)
    ct, st = np.cos(t), np.sin(t)
    e = 2.0 / m[:, None]
    px = b[:, None] * np.sign(ct) * np.abs(ct) ** e
    py = a[:, None] * np.sign(st) * np.abs(st) ** e
    seg = np.hypot(np.diff(px, axis=1), np.diff(py, axis=1))
    cum = np.concatenate([np.zeros((len(a), 1)), np.cumsum(seg, axis=1)], axis=1)
    s = cum / cum[:, -1:]
    rows = np.arange(len(a))[:, None]
    # One searchsorted over all particles: offset each row by its index so rows stay sorted.
    flat = (s + 2.0 * rows).ravel()
    target = (np.arange(n)[None, :] / n + 2.0 * rows).ravel()
    idx = np.clip(np.searchsorted(flat, target, side="right") - 1, 0, flat.size - 2)
    idx = idx.reshape(len(a), n) - rows * (k + 1)
    idx = np.clip(idx, 0, k - 1)
    s0 = np.take_along_axis(s, idx, 1)
    s1 = np.take_along_axis(s, idx + 1, 1)
    w = (np.arange(n)[None, :] / n - s0) / np.where(s1 > s0, s1 - s0, 1.0)
    # Interpolate the parameter, not the coordinates, so every point lies on the curve.
    tq = t[idx] * (1 - w) + t[idx + 1] * w
    ct, st = np.cos(tq), np.sin(tq)
    qx = b[:, None] * np.sign(ct) * np.abs(ct) ** e
    qy = a[:, None] * np.sign(st) * np.abs(st) ** e
    return np.stack([qx, qy], axis=-1)


def to_global(local_points, x, y, angle):
    """Local points (N, P, 2) of N particles to global coordinates."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    lx, ly = local_points[..., 0], local_points[..., 1]
    return np.stack([np.asarray(x)[:, None] + c * lx - s * ly,
                     np.asarray(y)[:, None] + s * lx + c * ly], axis=-1)


def boundary(x, y, a, b, m, angle, n: int):
    """n arc-length-even boundary points per particle, global coordinates (N, n, 2)."""
    return to_global(local_boundary(a, b, m, n), np.atleast_1d(x), np.atleast_1d(y),
                     np.atleast_1d(np.asarray(angle, dtype=float)))


def half_extents(a, b, m, angle):
    """Exact half-widths of the axis-aligned bounding box (support function of eq 1).

    The support function of |x/b|^m + |y/a|^m <= 1 in direction (u, v) is the dual norm
    (|b u|^q + |a v|^q)^(1/q), q = m/(m-1) (q = inf for the rhombus m = 1).
    """
    a, b, m, angle = (np.asarray(v, dtype=float) for v in (a, b, m, angle))
    c, s = np.cos(angle), np.sin(angle)

    with np.errstate(divide="ignore"):
        q = np.where(m > 1.0, m / np.maximum(m - 1.0, 0.0), np.inf)

    def support(u, v):  # direction (u, v) in local axes; scaled by the max to avoid overflow
        big = np.maximum(np.abs(b * u), np.abs(a * v))
        safe = np.where(big > 0, big, 1.0)
        return big * ((np.abs(b * u) / safe) ** q + (np.abs(a * v) / safe) ** q) ** (1.0 / q)

    # global x direction in local axes is (c, -s); global y is (s, c)
    return support(c, -s), support(s, c)
