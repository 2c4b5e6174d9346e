"""The paper's grid-ownership tessellation (section 4, Figs. 4-5).

1. A regular triangular point array (equilateral triangles, rows at y = 0 and y = H exactly)
   covers the specimen plus one ghost layer outside it; ghost points belong to the outline:
   BOTTOM/TOP platens below/above, LEFT/RIGHT free faces beside.
2. Each point inside is owned by the aggregate whose *boundary* is nearest (a point inside an
   aggregate is always nearest its own boundary, since any path out of a convex particle crosses
   it). Distances are to dense boundary samples (spacing h/2) through a KD-tree, which is
   within ~(h/2)^2/(8d) of the true distance d.
3. The array's triangulation is known from the indices (it is the Delaunay triangulation of
   the points; a test compares with scipy). Edge midpoints between two owners are boundary
   points of that pair; centroids of triangles with three owners are end points.
4. Per pair, a total-least-squares line through its boundary points; its end points are the
   three-owner points projected onto it (intersected with the outline where the third owner is
   the outline). The segment is the facet; platen facets lie on the platen surface.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial import cKDTree

from ..errors import CaseError
from ..geometry.placement import Mesostructure
from ..geometry.superellipse import area as se_area
from ..geometry.superellipse import boundary
from .lattice import BOTTOM, LEFT, RIGHT, TOP, Lattice

GHOSTS = 4  # owner ids -1..-4 are the outline; pair keys shift owners by this


def triangular_array(width: float, height: float, h: float):
    """Rows r = -1..R+1 at y = r dy (dy = H/R ~ h sqrt(3)/2), columns c = -1..C+1 at
    x = c h + (r odd) h/2. Returns (x, y, nrows, ncols)."""
    n_rows = max(1, round(height / (h * math.sqrt(3) / 2)))
    dy = height / n_rows
    n_cols = int(math.ceil(width / h)) + 1
    r = np.arange(-1, n_rows + 2)
    c = np.arange(-1, n_cols + 1)
    x = c[None, :] * h + (r[:, None] % 2) * (0.5 * h)
    y = np.broadcast_to(r[:, None] * dy, x.shape)
    return x.ravel(), np.ascontiguousarray(y).ravel(), len(r), len(c)


def array_triangles(nrows: int, ncols: int) -> np.ndarray:
    """Triangles (T, 3) of the array by index arithmetic (rows alternate their offset)."""
    rr, cc = np.meshgrid(np.arange(nrows - 1), np.arange(ncols - 1), indexing="ij")
    rr, cc = rr.ravel(), cc.ravel()
    p = rr * ncols + cc            # (r, c)
    q = p + 1                      # (r, c+1)
    up = p + ncols                 # (r+1, c)
    upr = up + 1                   # (r+1, c+1)
    # rows with an even array index (r = -1 is index 0, offset h/2) sit half a step right
    shifted = (rr % 2) == 0
    t1 = np.where(shifted[:, None], np.column_stack([p, q, upr]), np.column_stack([p, q, up]))
    t2 = np.where(shifted[:, None], np.column_stack([p, upr, up]),
                  np.column_stack([q, upr, up]))
    return np.concatenate([t1, t2])


def array_edges(nrows: int, ncols: int) -> np.ndarray:
    """Unique edges (E, 2) of the array's triangles, by index arithmetic."""
    idx = np.arange(nrows * ncols).reshape(nrows, ncols)
    horizontal = np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()])
    lower, upper = idx[:-1], idx[1:]
    shifted = (np.arange(nrows - 1) % 2 == 0)[:, None]
    # every point links to (r+1, c) and, if its row is shifted, (r+1, c+1), else (r+1, c-1)
    straight = np.column_stack([lower.ravel(), upper.ravel()])
    right = np.column_stack([lower[:, :-1].ravel(), upper[:, 1:].ravel()])
    left = np.column_stack([lower[:, 1:].ravel(), upper[:, :-1].ravel()])
    sr = np.broadcast_to(shifted, (nrows - 1, ncols - 1)).ravel()
    return np.concatenate([horizontal, straight, right[sr], left[~sr]])


def owners(meso: Mesostructure, x: np.ndarray, y: np.ndarray, h: float) -> np.ndarray:
    """Owner of each point: nearest particle boundary inside, outline ids outside."""
    own = np.full(x.shape, -99, dtype=np.int64)
    eps = 1e-9 * max(meso.width, meso.height)
    if meso.shape == "disk":     # outside the disk: its free outline (scenes add bearings)
        own[np.hypot(x - 0.5 * meso.width, y - 0.5 * meso.height) > 0.5 * meso.width + eps] \
            = LEFT
    own[(own == -99) & (x < -eps)] = LEFT
    own[x > meso.width + eps] = RIGHT
    own[y < -eps] = BOTTOM
    own[y > meso.height + eps] = TOP
    inside = own == -99
    perimeter = 4.0 * meso.b * 1.5    # generous bound of a super-ellipse's perimeter
    n_samples = int(max(64, math.ceil(perimeter.max() / (0.5 * h))))
    pts = boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, n_samples)
    tree = cKDTree(pts.reshape(-1, 2))
    _, idx = tree.query(np.column_stack([x[inside], y[inside]]), workers=-1)
    own[inside] = idx // n_samples
    return own


def _disk_tangent(points: np.ndarray, diameter: float):
    """Point and unit direction of the disk's tangent nearest each of ``points``."""
    r = 0.5 * diameter
    d = points - r
    u = d / np.maximum(np.hypot(*d.T), 1e-300)[:, None]
    return r + r * u, np.column_stack([-u[:, 1], u[:, 0]])


def _outline_line(g: np.ndarray, width: float, height: float):
    """Point and unit direction of the outline edge of ghost owner g (vectorised)."""
    o = np.zeros((len(g), 2))
    d = np.zeros((len(g), 2))
    o[g == TOP, 1] = height
    o[g == RIGHT, 0] = width
    d[(g == BOTTOM) | (g == TOP), 0] = 1.0
    d[(g == LEFT) | (g == RIGHT), 1] = 1.0
    return o, d


def _intersect(o1, d1, o2, d2):
    """Intersection of lines o1 + s d1 and o2 + t d2 (rows); NaN where parallel."""
    det = d1[:, 0] * (-d2[:, 1]) - d1[:, 1] * (-d2[:, 0])
    rhs = o2 - o1
    s = (rhs[:, 0] * (-d2[:, 1]) - rhs[:, 1] * (-d2[:, 0])) / np.where(
        np.abs(det) > 1e-12, det, np.nan)
    return o1 + s[:, None] * d1


def _group_extreme(group: np.ndarray, value: np.ndarray, n: int, largest: bool) -> np.ndarray:
    """Index (into value) of the min/max per group; -1 for empty groups."""
    order = np.lexsort((value if largest else -value, group))
    last = np.full(n, -1)
    last[group[order]] = order          # later (larger) entries overwrite earlier ones
    return last


def cell_areas_from_points(own: np.ndarray, x: np.ndarray, y: np.ndarray, nrows: int,
                           ncols: int, width: float, height: float, n_cells: int) -> np.ndarray:
    """Area of each cell as the union of its points' array cells (rows of width h, height dy),
    clipped to the specimen: the partition of the paper's grid, summing to W x H exactly."""
    inside = (own >= 0).reshape(nrows, ncols)
    X, Y = x.reshape(nrows, ncols), y.reshape(nrows, ncols)
    h = X[0, 1] - X[0, 0]
    dy = Y[1, 0] - Y[0, 0]
    left = np.maximum(X - 0.5 * h, 0.0)
    right = np.minimum(X + 0.5 * h, width)
    first = inside & ~np.pad(inside, ((0, 0), (1, 0)))[:, :-1]
    last = inside & ~np.pad(inside, ((0, 0), (0, 1)))[:, 1:]
    left = np.where(first, 0.0, left)
    right = np.where(last, width, right)
    bottom = np.maximum(Y - 0.5 * dy, 0.0)
    top = np.minimum(Y + 0.5 * dy, height)
    w = ((right - left) * (top - bottom))[inside]
    return np.bincount(own.reshape(nrows, ncols)[inside], w, n_cells)


def grid_tessellation(meso: Mesostructure, spacing: float,
                      knee_tolerance: float | None = None) -> Lattice:
    """Cells and facets of ``meso`` by grid ownership at the given spacing (mm).

    knee_tolerance (mm, default = the spacing): where a pair's boundary points stray farther
    than this from its fitted straight segment (a boundary curving round a particle's end),
    the facet becomes two straight pieces joined at the boundary point farthest from the chord
    of its end points; each piece carries one of the facet's two computational points. None
    keeps the paper's single straight segment for every facet (``float("inf")``).
    """
    if meso.n == 0:
        raise CaseError("tessellation: the specimen has no particles")
    h = float(spacing)
    tol = h if knee_tolerance is None else float(knee_tolerance)
    W, H = meso.width, meso.height
    t0 = time.perf_counter()
    x, y, nrows, ncols = triangular_array(W, H, h)
    own = owners(meso, x, y, h)
    t1 = time.perf_counter()
    counts = np.bincount(own[own >= 0], minlength=meso.n)
    if np.any(counts == 0):
        k = int(np.argmin(counts))
        raise CaseError(f"[tessellation] spacing = {h:g}: particle {k} (minor diameter "
                        f"{2 * meso.a[k]:.2f} mm) owns no grid point; use a spacing below "
                        f"{meso.a.min():.3g} mm")
    xy = np.column_stack([x, y])
    g = _boundary_points(own, xy, nrows, ncols, meso.n)
    lines = _fit_lines(g, meso, W, H)
    disk = meso.shape == "disk"
    ends, ends_raw, n_trip = _segment_ends(g, lines, h, W, H, disk)
    origin, direction = lines
    pair_lo, pair_hi = g["pair_lo"], g["pair_hi"]
    is_ghost = pair_lo < 0
    ci = np.where(is_ghost, pair_hi, pair_lo)
    cj = np.where(is_ghost, pair_lo, pair_hi)
    centres = np.column_stack([meso.x, meso.y])
    normal = np.column_stack([direction[:, 1], -direction[:, 0]])
    other = np.where(is_ghost[:, None], 0.5 * (ends[:, 0] + ends[:, 1]), centres[np.maximum(cj, 0)])
    normal[((other - centres[ci]) * normal).sum(1) < 0] *= -1
    tang = np.column_stack([-normal[:, 1], normal[:, 0]])
    swap = ((ends[:, 1] - ends[:, 0]) * tang).sum(1) < 0
    ends[swap] = ends[swap][:, ::-1]
    ends_raw[swap] = ends_raw[swap][:, ::-1]

    # knees where the straight segment strays from the boundary points
    mid, inv = g["mid"], g["inv_mid"]
    dev = np.abs(((mid - origin[inv]) * normal[inv]).sum(1))
    deviation = np.zeros(len(pair_lo))
    np.maximum.at(deviation, inv, dev)
    kneed = (deviation > tol) & ~is_ghost & (n_trip >= 2)
    ends[kneed] = ends_raw[kneed]
    verts = _polylines(ends, kneed, mid, inv, tol)

    seg_len = np.hypot(*(ends[:, 1] - ends[:, 0]).T)
    facet = (~is_ghost | (cj == BOTTOM) | (cj == TOP)) & (seg_len > 1e-9 * h)
    fc = np.column_stack([ci, cj])[facet]
    fends, fnormal = ends[facet], normal[facet]
    lij = np.where(fc[:, 1] >= 0,
                   np.hypot(*(centres[np.maximum(fc[:, 1], 0)] - centres[fc[:, 0]]).T),
                   np.abs(((fends[:, 0] - centres[fc[:, 0]]) * fnormal).sum(1)))
    pxy, pn, plen = polyline_points(verts[facet], fnormal)
    pieces = np.stack([verts[facet][:, :-1], verts[facet][:, 1:]], axis=2).reshape(-1, 2, 2)
    if disk:    # the points' array cells, scaled to the disk's area (its outline is curved)
        cell_area = counts * h * (H / (nrows - 3))
        cell_area *= meso.specimen_area / cell_area.sum()
    else:
        cell_area = cell_areas_from_points(own, x, y, nrows, ncols, W, H, meso.n)
    t2 = time.perf_counter()
    free = is_ghost & (cj != BOTTOM) & (cj != TOP) & (seg_len > 0)
    info = {"n_points": int(len(x)), "n_points_inside": int(np.sum(own >= 0)),
            "ownership_s": t1 - t0, "facets_s": t2 - t1, "n_kneed": int(kneed[facet].sum()),
            "pieces": np.concatenate([pieces, ends[free]]),
            "piece_cells": np.concatenate([np.repeat(fc, verts.shape[1] - 1, axis=0),
                                           np.column_stack([ci[free], cj[free]])]),
            "particle_area": se_area(meso.a, meso.b, meso.m), "shape": meso.shape,
            "specimen_area": meso.specimen_area}
    return Lattice(W, H, centres, cell_area, fc, fends, lij, pxy, pn, plen, "grid", h, info)


def _polylines(ends, kneed, mid, inv, tol):
    """Facet polylines (npair, 5, 2): straight A-B, or for ``kneed`` pairs two levels of
    Douglas-Peucker on the pair's boundary points (knees where they stray > tol)."""
    npair = len(ends)
    a, b = ends[:, 0], ends[:, 1]
    verts = a[:, None] + np.linspace(0, 1, 5)[None, :, None] * (b - a)[:, None]
    if not np.any(kneed):
        return verts
    use = kneed[inv]
    pm, pi = mid[use], inv[use]

    def farthest(p0, p1, group, n_groups):
        d = p1 - p0
        nrm = np.column_stack([-d[:, 1], d[:, 0]]) / np.maximum(np.hypot(*d.T), 1e-300)[:, None]
        dist = np.abs(((pm - p0) * nrm).sum(1))
        k = _group_extreme(group, dist, n_groups, True)
        ok = k >= 0
        ok[ok] = dist[k[ok]] > tol
        return k, ok

    k1, ok1 = farthest(a[pi], b[pi], pi, npair)
    knee1 = np.where(ok1[:, None], pm[np.maximum(k1, 0)], 0.5 * (a + b))
    d = b - a
    t_k = ((knee1 - a) * d).sum(1)
    side = (((pm - a[pi]) * d[pi]).sum(1) > t_k[pi]).astype(int)
    start = np.where(side[:, None] == 0, a[pi], knee1[pi])
    stop = np.where(side[:, None] == 0, knee1[pi], b[pi])
    k2, ok2 = farthest(start, stop, 2 * pi + side, 2 * npair)
    left = np.where(ok2[0::2, None], pm[np.maximum(k2[0::2], 0)], 0.5 * (a + knee1))
    right = np.where(ok2[1::2, None], pm[np.maximum(k2[1::2], 0)], 0.5 * (knee1 + b))
    has = ok1 & kneed
    verts[has] = np.stack([a, left, knee1, right, b], axis=1)[has]
    return verts


def polyline_points(verts: np.ndarray, normal: np.ndarray):
    """Two computational points per polyline facet: at 1/4 and 3/4 of its arc length, each
    with the normal of its half's chord (sign of ``normal``) and half the length."""
    seg = np.diff(verts, axis=1)
    seg_len = np.hypot(seg[..., 0], seg[..., 1])
    cum = np.concatenate([np.zeros((len(verts), 1)), np.cumsum(seg_len, axis=1)], axis=1)
    total = cum[:, -1]

    def at(frac):
        s = frac * total
        k = np.clip((cum[:, 1:] < s[:, None]).sum(1), 0, seg.shape[1] - 1)
        rows = np.arange(len(verts))
        w = (s - cum[rows, k]) / np.where(seg_len[rows, k] > 0, seg_len[rows, k], 1.0)
        return verts[rows, k] + w[:, None] * seg[rows, k]

    q0, q1, q2, q3, q4 = verts[:, 0], at(0.25), at(0.5), at(0.75), verts[:, -1]
    xy = np.empty((2 * len(verts), 2))
    xy[0::2], xy[1::2] = q1, q3
    chords = np.empty_like(xy)
    chords[0::2], chords[1::2] = q2 - q0, q4 - q2
    c_len = np.hypot(chords[:, 0], chords[:, 1])
    rep = np.repeat(normal, 2, axis=0)
    pn = np.where(c_len[:, None] > 0, np.column_stack([chords[:, 1], -chords[:, 0]])
                  / np.maximum(c_len, 1e-300)[:, None], rep)
    pn[(pn * rep).sum(1) < 0] *= -1
    return xy, pn, np.repeat(0.5 * total, 2)


def _boundary_points(own, xy, nrows, ncols, n):
    """Edge midpoints between two owners and three-owner centroids, grouped by pair."""
    tri = array_triangles(nrows, ncols)
    edges = array_edges(nrows, ncols)
    oa, ob = own[edges[:, 0]], own[edges[:, 1]]
    cut = (oa != ob) & ((oa >= 0) | (ob >= 0))
    lo, hi = np.minimum(oa[cut], ob[cut]), np.maximum(oa[cut], ob[cut])
    mid = 0.5 * (xy[edges[cut, 0]] + xy[edges[cut, 1]])
    base = n + GHOSTS
    keys, inv_mid = np.unique((lo + GHOSTS) * base + (hi + GHOSTS), return_inverse=True)
    o3 = np.sort(own[tri], axis=1)
    three = (o3[:, 0] != o3[:, 1]) & (o3[:, 1] != o3[:, 2]) & (o3[:, 2] >= 0)
    cen = xy[tri[three]].mean(axis=1)
    o3 = o3[three]
    t_lo = np.concatenate([o3[:, 0], o3[:, 0], o3[:, 1]])
    t_hi = np.concatenate([o3[:, 1], o3[:, 2], o3[:, 2]])
    t_third = np.concatenate([o3[:, 2], o3[:, 1], o3[:, 0]])
    t_xy = np.concatenate([cen, cen, cen])
    key_t = (t_lo + GHOSTS) * base + (t_hi + GHOSTS)
    pos = np.clip(np.searchsorted(keys, key_t), 0, len(keys) - 1)
    ok = (keys[pos] == key_t) & (t_hi >= 0)
    return {"pair_lo": keys // base - GHOSTS, "pair_hi": keys % base - GHOSTS, "mid": mid,
            "inv_mid": inv_mid.ravel(), "trip_pair": pos[ok], "trip_xy": t_xy[ok],
            "trip_third": t_third[ok]}


def _fit_lines(g, meso, W, H):
    """Total-least-squares line per pair; outline pairs get the outline edge."""
    inv, mid = g["inv_mid"], g["mid"]
    npair = len(g["pair_lo"])
    cnt = np.bincount(inv, minlength=npair).astype(float)
    mean = np.column_stack([np.bincount(inv, mid[:, k], npair) for k in (0, 1)]) / cnt[:, None]
    dev = mid - mean[inv]
    sxx = np.bincount(inv, dev[:, 0] ** 2, npair)
    syy = np.bincount(inv, dev[:, 1] ** 2, npair)
    sxy = np.bincount(inv, dev[:, 0] * dev[:, 1], npair)
    phi = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    direction = np.column_stack([np.cos(phi), np.sin(phi)])
    lo, hi = g["pair_lo"], g["pair_hi"]
    few = (cnt < 3) & (lo >= 0)
    if np.any(few):   # too few points for a direction: perpendicular to the centres' line
        dc = np.column_stack([meso.x[hi[few]] - meso.x[lo[few]],
                              meso.y[hi[few]] - meso.y[lo[few]]])
        direction[few] = np.column_stack([-dc[:, 1], dc[:, 0]]) / np.hypot(*dc.T)[:, None]
    origin = mean.copy()
    gp = lo < 0
    if meso.shape == "disk":       # every ghost is the circle: its tangent at the mean
        if np.any(gp):
            origin[gp], direction[gp] = _disk_tangent(mean[gp], W)
        return origin, direction
    if np.any(gp):
        o, d = _outline_line(lo[gp], W, H)
        horizontal = d[:, 0] > 0
        origin[gp] = np.where(horizontal[:, None], np.column_stack([mean[gp, 0], o[:, 1]]),
                              np.column_stack([o[:, 0], mean[gp, 1]]))
        direction[gp] = d
    return origin, direction


def _segment_ends(g, lines, h, W, H, disk: bool = False):
    """End points: three-owner points projected on the line (met with the outline where the
    third owner is the outline); both projected and raw, and the count of such points."""
    origin, direction = lines
    npair = len(origin)
    ti, txy, third = g["trip_pair"], g["trip_xy"], g["trip_third"]
    raw = txy.copy()
    proj = origin[ti] + ((txy - origin[ti]) * direction[ti]).sum(1)[:, None] * direction[ti]
    out = third < 0
    if np.any(out):
        o, d = (_disk_tangent(txy[out], W) if disk else _outline_line(third[out], W, H))
        hit = _intersect(origin[ti[out]], direction[ti[out]], o, d)
        # a line meeting the outline at a grazing angle would move the end far away
        ok = np.all(np.isfinite(hit), axis=1)
        ok[ok] = np.hypot(*(hit[ok] - txy[out][ok]).T) < 2.0 * h
        sub, rsub = proj[out], raw[out]
        sub[ok] = hit[ok]
        rsub[ok] = hit[ok]
        proj[out], raw[out] = sub, rsub
    t = ((proj - origin[ti]) * direction[ti]).sum(1)
    n_trip = np.bincount(ti, minlength=npair)
    i_min = _group_extreme(ti, t, npair, False)
    i_max = _group_extreme(ti, t, npair, True)
    tmin = np.where(i_min >= 0, t[np.maximum(i_min, 0)], np.inf)
    tmax = np.where(i_max >= 0, t[np.maximum(i_max, 0)], -np.inf)
    inv, mid = g["inv_mid"], g["mid"]
    tm = ((mid - origin[inv]) * direction[inv]).sum(1)
    m_min = tm[_group_extreme(inv, tm, npair, False)] - 0.5 * h
    m_max = tm[_group_extreme(inv, tm, npair, True)] + 0.5 * h
    short = n_trip < 2     # fewer than two end points: the boundary points' span, + h/2
    tmin[short] = np.minimum(tmin[short], m_min[short])
    tmax[short] = np.maximum(tmax[short], m_max[short])
    ends = np.stack([origin + tmin[:, None] * direction, origin + tmax[:, None] * direction], 1)
    ends[..., 0] = np.clip(ends[..., 0], 0.0, W)
    ends[..., 1] = np.clip(ends[..., 1], 0.0, H)
    ends_raw = ends.copy()
    has = ~short
    ends_raw[has, 0] = raw[i_min[has]]
    ends_raw[has, 1] = raw[i_max[has]]
    return ends, ends_raw, n_trip
