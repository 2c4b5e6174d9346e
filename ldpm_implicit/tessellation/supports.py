"""A tessellated specimen's boundary edited for a scene: the platen facets kept only under the
bearing strips that touch it (the supports and load plate of a bent beam), platen facets made
under strips on a free outline (a split disk's), and a sawn notch cut through the facets.

Both work on the facets only: the cells (their areas, masses and outlines) stay as the
tessellation made them, so that the figures draw the same specimen.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import CaseError
from .lattice import BOTTOM, TOP, Lattice

Intervals = tuple[tuple[float, float], ...]     # (x_lo, x_hi) strips along a face, mm


def _keep(lattice: Lattice, facets: np.ndarray, ends: np.ndarray | None = None) -> Lattice:
    """The lattice with only the facets ``facets`` (indices, in order); ``ends``: their new
    end points (F', 2, 2), each facet's two points re-placed at 1/4 and 3/4 of it."""
    points = np.stack([2 * facets, 2 * facets + 1], axis=1).ravel()
    xy, length = lattice.point_xy[points], lattice.point_length[points]
    f_ends = lattice.facet_ends[facets]
    if ends is not None:
        moved = np.any(np.abs(ends - f_ends) > 0, axis=(1, 2))
        a, b = ends[:, 0], ends[:, 1]
        quarter = np.stack([a + 0.25 * (b - a), a + 0.75 * (b - a)], axis=1).reshape(-1, 2)
        half = np.repeat(0.5 * np.hypot(*(b - a).T), 2)
        both = np.repeat(moved, 2)
        xy = np.where(both[:, None], quarter, xy)
        length = np.where(both, half, length)
        f_ends = ends
    return replace(lattice, facet_cells=lattice.facet_cells[facets], facet_ends=f_ends,
                   lij=lattice.lij[facets], point_xy=xy,
                   point_normal=lattice.point_normal[points], point_length=length,
                   info={**lattice.info, "n_facets_tessellated": lattice.n_facets})


def restrict_platens(lattice: Lattice, bottom: Intervals, top: Intervals) -> Lattice:
    """Platen facets cut to the strips ``bottom`` (on y = 0) and ``top`` (on y = H): a facet
    outside every strip goes (that face is free there), one that a strip's edge crosses is
    shortened to the strip. A facet under two strips keeps the first."""
    j = lattice.facet_cells[:, 1]
    ends = lattice.facet_ends.copy()
    keep = j >= 0
    for side, strips in ((BOTTOM, bottom), (TOP, top)):
        on = np.flatnonzero(j == side)
        x0 = ends[on, :, 0].min(axis=1)
        x1 = ends[on, :, 0].max(axis=1)
        taken = np.zeros(len(on), bool)
        for lo, hi in strips:
            a, b = np.maximum(x0, lo), np.minimum(x1, hi)
            hit = (b > a + 1e-9 * max(lattice.width, 1.0)) & ~taken
            rows = on[hit]
            # the facet's ends in the order it had them (its tangent's direction)
            forward = ends[rows, 1, 0] >= ends[rows, 0, 0]
            ends[rows, 0, 0] = np.where(forward, a[hit], b[hit])
            ends[rows, 1, 0] = np.where(forward, b[hit], a[hit])
            taken |= hit
        keep[on[taken]] = True
    facets = np.flatnonzero(keep)
    return _keep(lattice, facets, ends[facets])


def cut_notch(lattice: Lattice, x: float, depth: float) -> Lattice:
    """A sawn notch from the bottom face at x (mm) up to ``depth`` (mm): the facets whose strut
    (centre to centre) crosses the plane x below the notch's tip are removed, as a saw cut
    through the particles would part them. A cell left without a facet is refused."""
    if depth <= 0:
        return lattice
    i, j = lattice.facet_cells.T
    inner = j >= 0
    ci = lattice.centres[i]
    cj = lattice.centres[np.maximum(j, 0)]
    dx_i, dx_j = ci[:, 0] - x, cj[:, 0] - x
    crosses = inner & (dx_i * dx_j < 0)
    t = np.where(crosses, dx_i / np.where(crosses, dx_i - dx_j, 1.0), 0.0)
    y_cross = ci[:, 1] + t * (cj[:, 1] - ci[:, 1])
    cut = crosses & (y_cross < depth)
    kept = np.flatnonzero(~cut)
    out = _keep(lattice, kept)
    touched = np.bincount(out.facet_cells[:, 0], minlength=out.n_cells) + np.bincount(
        out.facet_cells[:, 1][out.facet_cells[:, 1] >= 0], minlength=out.n_cells)
    if np.any(touched == 0):
        k = int(np.argmin(touched))
        raise CaseError(f"[notch] depth = {depth:g}: cell {k} at ({lattice.centres[k, 0]:.1f}, "
                        f"{lattice.centres[k, 1]:.1f}) mm is left with no facet; a notch "
                        "that does not end inside a particle, or finer aggregates")
    return replace(out, info={**out.info, "notch_facets_cut": int(cut.sum())})


def add_bearings(lattice: Lattice, bottom: Intervals, top: Intervals) -> Lattice:
    """Platen facets on a free outline (a disk's) under the strips ``bottom`` (on y = 0) and
    ``top`` (on y = H): each free outline piece of a cell in the lower (upper) half that a
    strip overlaps in x becomes a facet to BOTTOM (TOP) on the strip's line, over the
    overlap, its normal across the strip, l_ij the centre's distance to it. The strip is a
    flat plate: the disk's rise of R - sqrt(R^2 - b^2/4) under its edges is not modelled."""
    pieces, cells = lattice.info["pieces"], lattice.info["piece_cells"]
    free = cells[:, 1] < 0
    free[free] = (cells[free, 1] != BOTTOM) & (cells[free, 1] != TOP)
    p, c = pieces[free], cells[free, 0]
    mid_y = p[:, :, 1].mean(axis=1)
    x0, x1 = p[:, :, 0].min(axis=1), p[:, :, 0].max(axis=1)
    new_cells, new_ends, new_normal, new_lij = [], [], [], []
    for side, strips, y, lower in ((BOTTOM, bottom, 0.0, True),
                                   (TOP, top, lattice.height, False)):
        half = mid_y < 0.5 * lattice.height if lower else mid_y >= 0.5 * lattice.height
        for lo, hi in strips:
            a, b = np.maximum(x0, lo), np.minimum(x1, hi)
            hit = half & (b > a + 1e-9 * lattice.width)
            k = np.flatnonzero(hit)
            ends = np.zeros((k.size, 2, 2))
            # ordered along the tangent t = n rotated +90 degrees (n = (0, -1) at the
            # bottom: t = (1, 0); at the top n = (0, 1): t = (-1, 0))
            ends[:, 0, 0], ends[:, 1, 0] = (a[k], b[k]) if lower else (b[k], a[k])
            ends[:, :, 1] = y
            new_cells.append(np.column_stack([c[k], np.full(k.size, side)]))
            new_ends.append(ends)
            new_normal.append(np.tile([0.0, -1.0 if lower else 1.0], (k.size, 1)))
            new_lij.append(np.abs(lattice.centres[c[k], 1] - y))
    cells_add = np.concatenate(new_cells)
    if not np.any(cells_add[:, 1] == BOTTOM) or not np.any(cells_add[:, 1] == TOP):
        raise CaseError("[loading] strip_width: no cell's outline lies under a bearing strip "
                        "(a wider strip or a finer grid)")
    ends_add = np.concatenate(new_ends)
    a, b = ends_add[:, 0], ends_add[:, 1]
    xy = np.stack([a + 0.25 * (b - a), a + 0.75 * (b - a)], axis=1).reshape(-1, 2)
    length = np.repeat(0.5 * np.hypot(*(b - a).T), 2)
    normal = np.repeat(np.concatenate(new_normal), 2, axis=0)
    return replace(lattice,
                   facet_cells=np.concatenate([lattice.facet_cells, cells_add]),
                   facet_ends=np.concatenate([lattice.facet_ends, ends_add]),
                   lij=np.concatenate([lattice.lij, np.concatenate(new_lij)]),
                   point_xy=np.concatenate([lattice.point_xy, xy]),
                   point_normal=np.concatenate([lattice.point_normal, normal]),
                   point_length=np.concatenate([lattice.point_length, length]),
                   info={**lattice.info, "n_bearing_facets": int(len(cells_add))})
