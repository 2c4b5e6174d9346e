"""Where a scene needs particles, from an elastic pre-solve of the whole specimen as a
continuum (the a-priori zone of ``[model] adaptive``).

The stress measure is the largest principal stress of the stress averaged over a disc of
radius d_max (a point's own stress is singular at a notch's tip and means nothing below the
aggregate's size). The load of the expected peak is taken as the one at which that measure
reaches the strength at its most stressed point: the zone, where it exceeds ``threshold`` x
the strength, is then where it exceeds ``threshold`` x its maximum, and it depends neither
on E nor on the strength. It is a lower bound of the peak's (the fracture process zone
grows before a notched beam's peak): the benchmark charts what the threshold costs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from .elastic import (
    ElasticConstants,
    averaging_matrix,
    element_strains,
    principal_max,
    stiffness,
)
from .mesh import RegionMesh


@dataclass(frozen=True)
class Presolve:
    """The pre-solve's mesh, its measure over its maximum per element (``ratio``), the zone
    (elements with ratio >= threshold) and the strip [x0, x1] (mm) that holds it."""

    mesh: RegionMesh
    ratio: np.ndarray
    zone: np.ndarray
    x0: float
    x1: float


def notched_beam_mesh(length: float, depth: float, size: float, notch_depth: float = 0.0,
                      notch_width: float = 0.0, breaks: tuple[float, ...] = ()) -> RegionMesh:
    """Triangles of a beam L x D (mm) with a notch of ``notch_depth`` x ``notch_width`` at
    mid-span (a slot without elements), about ``size`` mm; ``breaks``: x lines the mesh has
    (the bearings' edges)."""
    xs = np.linspace(0.0, length, max(2, int(np.ceil(length / size))) + 1)
    ys = np.linspace(0.0, depth, max(2, int(np.ceil(depth / size))) + 1)
    mid = 0.5 * length
    if notch_depth > 0:
        xs = np.concatenate([xs, [mid - 0.5 * notch_width, mid + 0.5 * notch_width]])
        ys = np.concatenate([ys, [notch_depth]])
    xs = np.unique(np.round(np.concatenate([xs, [b for b in breaks if 0 < b < length]]), 9))
    ys = np.unique(np.round(ys, 9))
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    points = np.column_stack([X.ravel(), Y.ravel()])
    ny = len(ys)
    i, j = np.meshgrid(np.arange(len(xs) - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    b, d = a + ny, a + 1
    e = b + 1
    tri = np.concatenate([np.column_stack([a, b, e]), np.column_stack([a, e, d])])
    c = points[tri].mean(axis=1)
    slot = (np.abs(c[:, 0] - mid) < 0.5 * notch_width) & (c[:, 1] < notch_depth)
    tri = tri[~slot]
    used, tri = np.unique(tri, return_inverse=True)
    tri = tri.reshape(-1, 3)
    points = points[used]
    cell = np.full(len(points), -1, dtype=np.int64)
    return RegionMesh(points, tri, cell, points[:, 1] <= 0.0, points[:, 1] >= depth)


def bending_presolve(length: float, depth: float, supports, load_plate, notch_depth: float,
                     notch_width: float, d_max: float, threshold: float, nu: float = 0.2,
                     pad: float | None = None) -> Presolve:
    """The a-priori zone of a notched beam in three-point bending (mm; ``supports``,
    ``load_plate``: x ranges on the bottom and top faces) and the full-height strip about
    mid-span that holds it with ``pad`` (default 2 d_max) to spare, at least the load
    plate's width and 3 d_max each side of mid-span."""
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold = {threshold}: must be in (0, 1]")
    breaks = tuple(x for strip in (*supports, *load_plate) for x in strip)
    mesh = notched_beam_mesh(length, depth, max(0.5 * d_max, depth / 60.0), notch_depth,
                             notch_width, breaks)
    constants = ElasticConstants(1.0, nu)
    K = stiffness(mesh, constants).tocsr()
    n = mesh.n_nodes
    x = mesh.points[:, 0]
    fixed = []
    for lo, hi in supports:
        under = np.flatnonzero(mesh.bottom & (x >= lo - 1e-9) & (x <= hi + 1e-9))
        fixed += list(2 * under + 1)
    fixed.append(2 * int(np.flatnonzero(mesh.bottom)[np.argmin(np.abs(
        x[mesh.bottom] - 0.5 * sum(supports[0])))]))
    load = np.zeros(2 * n)
    for lo, hi in load_plate:
        on = np.flatnonzero(mesh.top & (x >= lo - 1e-9) & (x <= hi + 1e-9))
        load[2 * on + 1] = -1.0 / len(on)
    free = np.setdiff1d(np.arange(2 * n), fixed)
    u = np.zeros(2 * n)
    u[free] = spla.spsolve(K[free][:, free].tocsc(), load[free])
    sigma = element_strains(mesh, u.reshape(-1, 2)) @ constants.matrix().T
    ratio = averaged_principal(mesh, sigma, d_max)
    zone = ratio >= threshold
    centroid = mesh.points[mesh.triangles].mean(axis=1)
    mid = 0.5 * length
    pad = 2.0 * d_max if pad is None else pad
    plate = max(abs(b - mid) for strip in load_plate for b in strip)
    half = max(np.max(np.abs(centroid[zone, 0] - mid)) + pad, plate + pad, 3.0 * d_max)
    return Presolve(mesh, ratio, zone, max(0.0, mid - half), min(length, mid + half))


def averaged_principal(mesh: RegionMesh, sigma: np.ndarray, radius: float) -> np.ndarray:
    """Per element, the largest principal stress of the mean stress over ``radius``
    (elastic.averaging_matrix), over its maximum (tension positive)."""
    s1 = principal_max(averaging_matrix(mesh, radius) @ sigma)
    return s1 / s1.max()
