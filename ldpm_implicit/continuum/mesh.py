"""The continuum's triangles beside a lattice zone: nodes shared with the zone's edge cells.

A zone is a full-height strip x in [0, w] of the specimen tessellated on its own (its cut
faces x = 0 and x = w are the lattice's free LEFT and RIGHT faces). The continuum on each
side runs from the specimen's end to the polyline through the centres of the cells whose
outline lies on that face (the chain, sorted by height), meshed in rows: one row at the
height of each chain cell, plus one on the bottom and one on the top face; along a row the
nodes run evenly from the end to the cut face, and the row's last node is the chain cell's
centre: the continuum shares it with the lattice (continuum/elastic.py says why). The chain
cells' facets to each other reach past that polyline into the continuum; ``trim_chain``
cuts them at it, so that the two regions neither overlap nor leave a gap.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..tessellation.lattice import LEFT, RIGHT, Lattice


@dataclass(frozen=True)
class RegionMesh:
    """Triangles of one side's continuum (mm). ``points`` (n, 2), ``triangles`` (t, 3)
    counter-clockwise; ``cell`` (n,): the lattice cell a node is shared with (-1: the
    continuum's own node); ``bottom``, ``top`` (n,) bool: on the face y = 0, y = H."""

    points: np.ndarray
    triangles: np.ndarray
    cell: np.ndarray
    bottom: np.ndarray
    top: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.points)


def edge_chain(lattice: Lattice, side: int) -> np.ndarray:
    """The cells whose outline lies on the cut face ``side`` (LEFT or RIGHT), bottom to top
    by their centres' heights (the rows of side_mesh must rise)."""
    cells = lattice.info["piece_cells"]
    on = cells[:, 1] == side
    if not np.any(on):
        raise ValueError(f"lattice: no cell on its {'left' if side == LEFT else 'right'} "
                         "face (a lattice tessellated with its free faces is needed)")
    ids = np.unique(cells[on, 0])
    return ids[np.argsort(lattice.centres[ids, 1], kind="stable")]


def side_mesh(lattice: Lattice, side: int, end: float, size: float,
              breaks: tuple[float, ...] = ()) -> RegionMesh:
    """The continuum between the zone's cut face ``side`` and the specimen's end at x =
    ``end`` (mm, in the zone's coordinates: < 0 on the left, > w on the right), elements
    about ``size`` mm along the rows, with node columns at ``breaks`` (x, mm: a bearing's
    edges and centre, so that the support acts where the lattice's would: a support half an
    element off moved a D = 93 mm beam's stiffness by 4 %)."""
    if side not in (LEFT, RIGHT):
        raise ValueError(f"side = {side}: LEFT ({LEFT}) or RIGHT ({RIGHT})")
    chain = edge_chain(lattice, side)
    c = lattice.centres[chain]
    # rows: the bottom face, the chain's centres, the top face (at the chain's ends' x)
    row_x = np.concatenate([[c[0, 0]], c[:, 0], [c[-1, 0]]])
    row_y = np.concatenate([[0.0], c[:, 1], [lattice.height]])
    row_cell = np.concatenate([[-1], chain, [-1]])
    face = 0.0 if side == LEFT else lattice.width
    m = max(2, int(np.ceil(abs(face - end) / size)))
    cols = np.linspace(end, face, m + 1)                   # along a row: end -> face
    lo, hi = min(end, face), max(end, face)
    inner = [b for b in breaks if lo < b < hi]
    cols = np.unique(np.round(np.concatenate([cols, inner]), 9))
    cols = cols if end < face else cols[::-1]
    if np.any((row_x - face) * (face - end) <= 0):
        raise ValueError("continuum mesh: a chain cell's centre on or outside the cut face")
    m = len(cols)          # the columns, then each row's chain centre
    px = np.column_stack([np.repeat(cols[None, :], len(row_x), axis=0), row_x])
    py = np.repeat(row_y[:, None], m + 1, axis=1)
    points = np.column_stack([px.ravel(), py.ravel()])
    cell = np.full(points.shape[0], -1, dtype=np.int64)
    cell[np.arange(len(row_x)) * (m + 1) + m] = row_cell
    rows, cols = np.meshgrid(np.arange(len(row_x) - 1), np.arange(m), indexing="ij")
    a = (rows * (m + 1) + cols).ravel()
    b, d = a + 1, a + m + 1          # a: (row, col), b: its next column, d: its next row
    e = d + 1
    # the quads' diagonals alternate, so the mesh has no preferred direction
    flip = ((rows + cols) % 2 == 1).ravel()
    tri = np.concatenate([np.where(flip[:, None], np.column_stack([a, b, e]),
                                   np.column_stack([a, b, d])),
                          np.where(flip[:, None], np.column_stack([a, e, d]),
                                   np.column_stack([b, e, d]))])
    tri = _counter_clockwise(points, tri)
    bottom = np.zeros(points.shape[0], bool)
    bottom[:m + 1] = True
    top = np.zeros(points.shape[0], bool)
    top[-(m + 1):] = True
    return RegionMesh(points, tri, cell, bottom, top)


def trim_chain(lattice: Lattice, side: int) -> Lattice:
    """The lattice with the chain's half-facets on ``side`` cut where side_mesh's continuum
    begins: one between two chain cells at their strut (the segment between the centres,
    a piece of the polyline the continuum ends on), one between a chain cell and a platen
    at the vertical through the cell's centre (the continuum's bottom and top rows end
    there); only the part on the lattice's side is kept (a computational point's length
    and position; its normal, and the facets' ends, as they were). Without it the strip
    between the chain's centres and the face counted twice."""
    chain = edge_chain(lattice, side)
    on = np.zeros(lattice.n_cells + 1, bool)
    on[chain] = True
    i, j = lattice.point_cells.T
    inner = j >= 0
    jj = np.maximum(j, 0)
    p = np.flatnonzero(on[i] & ((inner & on[jj]) | ~inner))
    if p.size == 0:
        return lattice
    seg = lattice.half_segments()[p]                       # (k, 2, 2)
    ci = lattice.centres[i[p]]
    d = np.where(inner[p, None], lattice.centres[jj[p]] - ci, [[0.0, 1.0]])
    normal = np.column_stack([-d[:, 1], d[:, 0]])
    inward = 1.0 if side == LEFT else -1.0                # the lattice lies at +x of LEFT
    normal *= np.where(normal[:, 0] * inward >= 0, 1.0, -1.0)[:, None]
    s = np.einsum("kij,kj->ki", seg - ci[:, None, :], normal)   # > 0: the lattice's side
    a, b = seg[:, 0], seg[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(s[:, 0] / (s[:, 0] - s[:, 1]), 0.0, 1.0)
    cross = a + np.nan_to_num(t)[:, None] * (b - a)
    a2 = np.where((s[:, 0] >= 0)[:, None], a, cross)
    b2 = np.where((s[:, 1] >= 0)[:, None], b, cross)
    gone = (s[:, 0] < 0) & (s[:, 1] < 0)
    xy = lattice.point_xy.copy()
    length = lattice.point_length.copy()
    xy[p] = np.where(gone[:, None], xy[p], 0.5 * (a2 + b2))
    length[p] = np.where(gone, 0.0, np.hypot(*(b2 - a2).T))
    return replace(lattice, point_xy=xy, point_length=length,
                   info={**lattice.info, f"chain_points_trimmed_{side}": int(p.size)})


def signed_area2(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t,) twice each triangle's signed area (> 0: counter-clockwise), mm^2."""
    p = points[tri]
    return ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
            - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))


def _counter_clockwise(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    area2 = signed_area2(points, tri)
    if np.any(np.abs(area2) <= 0):
        raise ValueError("continuum mesh: a degenerate triangle (two chain cells at one "
                         "height)")
    out = tri.copy()
    neg = area2 < 0
    out[neg, 1], out[neg, 2] = tri[neg, 2], tri[neg, 1]
    return out
