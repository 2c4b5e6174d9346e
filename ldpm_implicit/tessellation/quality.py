"""Measures of a tessellation: containment of the aggregates, closure, polygons for output.

Every cell boundary is kept as straight pieces (``lattice.info["pieces"]``, with their two
cells), the facets' segments plus the pieces on the outline.
"""

from __future__ import annotations

import numpy as np

from ..geometry.placement import Mesostructure
from ..geometry.superellipse import boundary
from .lattice import Lattice


def _cell_pieces(lattice: Lattice):
    """Pieces per cell, padded: (N, K, 2, 2) and a validity mask (N, K)."""
    pieces, cells = lattice.info["pieces"], lattice.info["piece_cells"]
    owner = np.concatenate([cells[:, 0], cells[:, 1]])
    seg = np.concatenate([pieces, pieces])
    keep = owner >= 0
    owner, seg = owner[keep], seg[keep]
    order = np.argsort(owner, kind="stable")
    owner, seg = owner[order], seg[order]
    counts = np.bincount(owner, minlength=lattice.n_cells)
    k = int(counts.max()) if counts.size else 0
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(owner)) - start[owner]
    padded = np.zeros((lattice.n_cells, k, 2, 2))
    valid = np.zeros((lattice.n_cells, k), dtype=bool)
    padded[owner, slot] = seg
    valid[owner, slot] = True
    return padded, valid


def containment(lattice: Lattice, meso: Mesostructure, n_samples: int = 200) -> np.ndarray:
    """Per aggregate: the fraction of its boundary samples inside its own cell.

    A sample p is inside cell i when the segment from the centre c_i to p crosses none of the
    pieces of cell i's boundary (c_i is inside the cell, and any way out crosses the boundary).
    """
    samples = boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, n_samples)
    pieces, valid = _cell_pieces(lattice)
    # (cells 0 .. N-1 are the particles'; a continuum's bearing bodies follow them)
    pieces, valid = pieces[:meso.n], valid[:meso.n]
    c = lattice.centres[:meso.n, None, None, :]           # (N, 1, 1, 2)
    p = samples[:, :, None, :]                            # (N, S, 1, 2)
    q0 = pieces[:, None, :, 0, :]                         # (N, 1, K, 2)
    q1 = pieces[:, None, :, 1, :]

    def orient(a, b, x):
        return (b[..., 0] - a[..., 0]) * (x[..., 1] - a[..., 1]) - (
            b[..., 1] - a[..., 1]) * (x[..., 0] - a[..., 0])

    d1, d2 = orient(q0, q1, c), orient(q0, q1, p)
    d3, d4 = orient(c, p, q0), orient(c, p, q1)
    crosses = (d1 * d2 < 0) & (d3 * d4 < 0) & valid[:, None, :]
    return 1.0 - crosses.any(axis=2).mean(axis=1)


def closure(lattice: Lattice) -> float:
    """sum(facet length x l_ij) / (2 x specimen area): 1 for an affine-exact 2D network."""
    area = lattice.info.get("specimen_area", lattice.width * lattice.height)
    return float((lattice.facet_length() * lattice.lij).sum() / (2.0 * area))


def cell_polygons(lattice: Lattice) -> list[np.ndarray]:
    """Each cell's polygon: its pieces' end points ordered by angle around the centre."""
    pieces, valid = _cell_pieces(lattice)
    out = []
    for k in range(lattice.n_cells):
        pts = pieces[k][valid[k]].reshape(-1, 2)
        rounded = np.round(pts / (1e-6 * max(lattice.width, lattice.height)))
        _, first = np.unique(rounded, axis=0, return_index=True)
        pts = pts[np.sort(first)]
        ang = np.arctan2(pts[:, 1] - lattice.centres[k, 1], pts[:, 0] - lattice.centres[k, 0])
        out.append(pts[np.argsort(ang)])
    return out
