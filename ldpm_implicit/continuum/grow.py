"""A zone of particles that grows during the loading (``[model] grow``; Eliáš 2016's adaptive
discrete model, docs/adaptive.md).

After each accepted step the continuum's stress measure (ElasticRegion.max_principal: the
largest principal stress averaged over d_max) is compared with ``threshold`` x sigma_t. Where
it reaches it, the strip widens about mid-span to hold the hot elements with the a-priori
zone's pad (``grown``), the wider strip's lattice is built from the whole specimen's
aggregates (zone.strip_lattice: on the tessellation's grid, so its cells away from the old
cut faces are the old ones, bit for bit), the run's state moves onto it (``transfer``) and
the step is redone from the last accepted state:

- a cell that was a cell keeps its (u, v, theta); a new one starts from the continuum's P1
  field at its centre and the element's rotation 1/2 (dv/dx - du/dy);
- a facet point keeps its whole state where the point is the same (the same two cells, the
  same place) and its history where only its place moved (the old edge cells' trimmed
  facets), and a new point starts from virgin history at the transferred strains (it was
  continuum: elastic);
- the platens keep theirs, the bearing bodies theirs or the field's.

The transferred state is then brought into balance at the same load point's displacement
(one Newton solve, no external work) before the step is redone. What is not exact is
reported per growth: the stored energy's change at the transfer (the lattice and the
continuum are not the same elastic body), and the load's change in the rebalance."""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.spatial import cKDTree

from ..mechanics.facet_law import FacetState
from ..mechanics.model import evaluate
from .elastic import element_gradients, principal_max
from .zone import Zone, on_grid

MATCH_MM = 1e-6       # cells (points) closer than this in the specimen's frame are the same
STATE_FIELDS = tuple(f.name for f in fields(FacetState))
MAX_GROWTHS = 50      # a safety stop: a zone that grew this often is the whole specimen


@dataclass(frozen=True)
class Growth:
    """The zone's growth: from ``zone`` (its strip) at ``limit`` (MPa: threshold x sigma_t),
    ``pad`` (mm, each side of the hot elements) and ``spacing`` (the tessellation's grid,
    mm) in a specimen of ``length`` (mm)."""

    zone: Zone
    limit: float
    pad: float
    spacing: float
    length: float

    def hot_half_width(self, region, q: np.ndarray) -> float | None:
        """Half the width (mm, about mid-span) the strip needs to hold the continuum's
        elements at or above the limit with the pad; None if none is."""
        mid = 0.5 * self.length
        half = -np.inf
        averaging = region.averaging or (None,) * len(region.sides)
        for side, A, sigma in zip(region.sides, averaging, region.stresses(q)):
            s1 = principal_max(A @ sigma if A is not None else sigma)
            hot = s1 >= self.limit
            if np.any(hot):
                mesh = side.mesh
                x = mesh.points[mesh.triangles[hot]].mean(axis=1)[:, 0] + region.offset
                half = max(half, float(np.max(np.abs(x - mid))) + self.pad)
        return None if half == -np.inf else half

    def grown(self, half: float) -> Zone:
        """The strip about mid-span of at least ``half`` and a pad more than the present
        one's (the hot elements lie beside its cut faces), on the grid; the whole specimen
        where less than a pad of continuum would be left."""
        mid = 0.5 * self.length
        half = max(half, 0.5 * self.zone.width + self.pad)
        x0 = mid - half
        if x0 < self.pad:
            return replace(self.zone, x0=0.0, x1=self.length)
        return on_grid(replace(self.zone, x0=x0, x1=self.length - x0), self.spacing)


# ------------------------------------------------------------------ the state's transfer
def specimen_xy(lattice) -> np.ndarray:
    """The cells' centres in the specimen's frame (mm)."""
    off = lattice.continuum.offset if lattice.continuum is not None else 0.0
    return lattice.centres + np.array([off, 0.0])


def cell_map(old, new) -> np.ndarray:
    """(new.n_cells,) the old cell at each new cell's centre (-1: a new cell)."""
    d, k = cKDTree(specimen_xy(old)).query(specimen_xy(new), distance_upper_bound=MATCH_MM)
    return np.where(np.isfinite(d), k, -1)


def locate(points: np.ndarray, triangles: np.ndarray, xy: np.ndarray):
    """Per query point (mm), the triangle holding it and its barycentric coordinates (the
    triangle whose smallest coordinate is largest: the holding one, or the nearest for a
    point on an edge to rounding)."""
    p = points[triangles]                                   # (t, 3, 2)
    v0, v1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    tri = np.empty(len(xy), dtype=np.int64)
    bary = np.empty((len(xy), 3))
    for lo in range(0, len(xy), 256):        # (256 x t pairs at a time: memory, not speed)
        d = xy[lo:lo + 256, None, :] - p[None, :, 0]
        b1 = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / det
        b2 = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / det
        b = np.stack([1.0 - b1 - b2, b1, b2], axis=-1)
        best = np.argmax(b.min(axis=-1), axis=1)
        tri[lo:lo + 256] = best
        bary[lo:lo + 256] = b[np.arange(len(best)), best]
    return tri, bary


def continuum_motion(region, q: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(n, 3) the continuum's (u, v, omega) at points ``xy`` (specimen frame, mm): its P1
    displacement and its element's rotation 1/2 (dv/dx - du/dy), from the side nearest
    each point."""
    out = np.zeros((len(xy), 3))
    best = np.full(len(xy), -np.inf)
    local = xy - np.array([region.offset, 0.0])
    for side in region.sides:
        mesh = side.mesh
        u = side.displacements(q)
        tri, bary = locate(mesh.points, mesh.triangles, local)
        inside = bary.min(axis=1)
        take = inside > best
        g = element_gradients(mesh, u)[tri]                 # (n, 2, 2): d(u, v)/d(x, y)
        uv = np.einsum("nk,nkj->nj", bary, u[mesh.triangles[tri]])
        omega = 0.5 * (g[:, 1, 0] - g[:, 0, 1])
        out[take] = np.column_stack([uv, omega])[take]
        best = np.maximum(best, inside)
    return out


def transfer_q(old, new, cells: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The old lattice's displacements ``q`` on the new one (``cells``: cell_map): matched
    cells and the platens keep theirs; new cells take the continuum's motion; a new
    bearing body its displacement (its rotation is held at zero)."""
    n_old, n_new = old.n_cells, new.n_cells
    out = np.zeros(3 * (n_new + 2))
    kept = cells >= 0
    for c in range(3):
        out[c:3 * n_new:3][kept] = q[c:3 * n_old:3][cells[kept]]
    fresh = np.flatnonzero(~kept)
    if fresh.size:
        motion = continuum_motion(old.continuum, q, specimen_xy(new)[fresh])
        if new.continuum is not None:
            motion[np.isin(fresh, new.continuum.bodies), 2] = 0.0
        for c in range(3):
            out[3 * fresh + c] = motion[:, c]
    out[3 * n_new:] = q[3 * n_old:]
    return out


def point_map(old, new, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P_new,) the old point of each new point (-1: new) and whether it is the same point
    (same two cells, parity, place and length). Points are matched by their facet's two
    cells (platens by their ids) and their place in it (2f or 2f + 1); an old point of no
    length is not matched."""
    def keys(lattice, ids):
        fc = lattice.point_cells
        i = ids[fc[:, 0]]
        j = np.where(fc[:, 1] >= 0, ids[np.maximum(fc[:, 1], 0)], fc[:, 1])
        parity = np.arange(len(fc)) % 2
        valid = (i >= 0) & ((fc[:, 1] < 0) | (j >= 0))
        base = old.n_cells + 8
        return np.where(valid, ((i + 8) * base + (j + 8)) * 2 + parity, -1)

    k_old = keys(old, np.arange(old.n_cells))
    k_new = keys(new, cells)
    order = np.argsort(k_old)
    pos = np.clip(np.searchsorted(k_old[order], k_new), 0, len(order) - 1)
    match = np.where((k_new >= 0) & (k_old[order][pos] == k_new), order[pos], -1)
    # a point the old edge's trim cut to nothing carried no force, and its history means
    # nothing (measured: a D = 500 mm beam's such point had "cracked" to 2 x the strength's
    # strain, and its copy kept Newton cycling after the growth): new
    match[match >= 0] = np.where(old.point_length[match[match >= 0]] > 0,
                                 match[match >= 0], -1)
    ok = match >= 0
    same = np.zeros(len(match), bool)
    m = match[ok]
    xy_old = old.point_xy[m] + np.array([old.continuum.offset, 0.0])
    off_new = new.continuum.offset if new.continuum is not None else 0.0
    xy_new = new.point_xy[ok] + np.array([off_new, 0.0])
    same[ok] = ((np.hypot(*(xy_old - xy_new).T) < MATCH_MM)
                & (np.abs(old.point_length[m] - new.point_length[ok]) < MATCH_MM))
    return match, same


def transfer_state(model, strains, state: FacetState, match: np.ndarray,
                   same: np.ndarray) -> FacetState:
    """The new points' facet state: an unchanged point's whole state; a moved one's history
    and a new one's virgin history, each taken from zero to its transferred ``strains``
    in one law evaluation (``model``: the new one)."""
    n = len(match)
    hist = FacetState.virgin(n)
    moved = match >= 0
    for name in ("eps_N_max", "eps_T_max", "yielded", "eps_T_slip"):
        getattr(hist, name)[moved] = getattr(state, name)[match[moved]]
    out = copy.deepcopy(hist)
    redo = np.flatnonzero(~same)
    if redo.size:
        eps = tuple(e[redo] for e in strains)
        res = evaluate(model, eps, hist.take(redo), redo, tangent="none")
        for name in STATE_FIELDS:
            getattr(out, name)[redo] = getattr(res.state, name)
    kept = np.flatnonzero(same)
    for name in STATE_FIELDS:
        getattr(out, name)[kept] = getattr(state, name)[match[kept]]
    return out


def per_point(values: np.ndarray, match: np.ndarray) -> np.ndarray:
    """An old per-point array on the new points (0 at a new point)."""
    out = np.zeros(len(match), dtype=values.dtype)
    out[match >= 0] = values[match[match >= 0]]
    return out
