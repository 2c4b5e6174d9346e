"""The classic 2D LDPM tessellation (paper section 2, Fig. 1), for any particle shape.

Delaunay triangulation of the particle centres plus boundary nodes on the outline (zero-size
particles at about the mean centre spacing). Each Delaunay edge is a strut; EdgeP is the middle
of its mortar part; TriP the centroid of the triangle's mortar part (triangle minus the particle
sectors at its corners, each a 24-point fan). Joining TriP and EdgeP in every triangle gives the
cells; a strut's facet is the two pieces TriP-EdgeP of its two triangles, each with its own
computational point (its middle) and normal.

Boundary nodes: struts to a node on the bottom or top edge (corners included) are platen
facets with l = the strut length (the node moves with the platen); struts to lateral nodes
close the cells but carry no facet (free surface). The cells of the boundary nodes themselves
are not part of the lattice, so the cell areas here do not add up to the specimen area.
For circles this is the model the paper starts from; for elongated particles its cell
boundaries cut through particles (Fig. 3), which ``containment`` measures.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from ..errors import CaseError
from ..geometry.placement import Mesostructure
from .lattice import BOTTOM, LEFT, RIGHT, TOP, Lattice

FAN = 24


def ray_radius(meso: Mesostructure, k: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Distance from centre k to its boundary along unit global directions (rows)."""
    c, s = np.cos(meso.angle[k]), np.sin(meso.angle[k])
    u = c * direction[..., 0] + s * direction[..., 1]
    v = -s * direction[..., 0] + c * direction[..., 1]
    m = meso.m[k]
    return (np.abs(u / meso.b[k]) ** m + np.abs(v / meso.a[k]) ** m) ** (-1.0 / m)


def boundary_nodes(width: float, height: float, spacing: float):
    """Nodes along the outline, corners included; with the side each lies on."""
    def along(length):
        n = max(1, int(round(length / spacing)))
        return np.linspace(0.0, length, n + 1)

    xs, ys = along(width), along(height)
    nodes = [np.column_stack([xs, np.zeros_like(xs)]),
             np.column_stack([xs, np.full_like(xs, height)]),
             np.column_stack([np.zeros(len(ys) - 2), ys[1:-1]]),
             np.column_stack([np.full(len(ys) - 2, width), ys[1:-1]])]
    side = np.concatenate([np.full(len(xs), BOTTOM), np.full(len(xs), TOP),
                           np.full(len(ys) - 2, LEFT), np.full(len(ys) - 2, RIGHT)])
    return np.concatenate(nodes), side


def classic_tessellation(meso: Mesostructure, node_spacing: float | None = None) -> Lattice:
    if meso.n < 1:
        raise CaseError("tessellation: the specimen has no particles")
    W, H = meso.width, meso.height
    spacing = node_spacing or float(np.sqrt(W * H / meso.n))
    bnodes, side = boundary_nodes(W, H, spacing)
    centres = np.column_stack([meso.x, meso.y])
    nodes = np.concatenate([centres, bnodes])
    n = meso.n
    owner = np.concatenate([np.arange(n), side])       # particle id, or the outline side
    tri = Delaunay(nodes).simplices
    # the mortar part of each strut, along both directions
    corner_xy = nodes[tri]                                      # (T, 3, 2)
    # EdgeP for the edge opposite to each corner k: between corners k+1 and k+2
    a_idx, b_idx = tri[:, [1, 2, 0]], tri[:, [2, 0, 1]]
    pa, pb = nodes[a_idx], nodes[b_idx]
    strut = pb - pa
    length = np.hypot(strut[..., 0], strut[..., 1])
    d = strut / length[..., None]
    ra = _radius(meso, a_idx, d)
    rb = _radius(meso, b_idx, -d)
    edgep = pa + d * (ra + 0.5 * (length - ra - rb))[..., None]
    trip = _mortar_centroid(meso, tri, corner_xy)

    # pieces TriP-EdgeP: for each triangle and each of its 3 edges (a, b)
    seg0 = np.broadcast_to(trip[:, None, :], edgep.shape).reshape(-1, 2)
    seg1 = edgep.reshape(-1, 2)
    oa, ob = owner[a_idx].ravel(), owner[b_idx].ravel()
    lij_all = length.ravel()
    # cell i = the particle (lower id for particle pairs), j = the other
    i = np.where(oa >= 0, np.where(ob >= 0, np.minimum(oa, ob), oa), ob)
    j = np.where(oa >= 0, np.where(ob >= 0, np.maximum(oa, ob), ob), oa)
    has_particle = i >= 0
    seg_vec = seg1 - seg0
    seg_len = np.hypot(seg_vec[:, 0], seg_vec[:, 1])
    normal = np.column_stack([seg_vec[:, 1], -seg_vec[:, 0]]) / np.where(
        seg_len > 0, seg_len, 1.0)[:, None]
    ci = centres[np.maximum(i, 0)]
    cj_xy = np.where((j >= 0)[:, None], centres[np.maximum(j, 0)],
                     np.where(oa[:, None] >= 0, pb.reshape(-1, 2), pa.reshape(-1, 2)))
    flip = ((cj_xy - ci) * normal).sum(1) < 0
    normal[flip] *= -1
    # cell areas over every piece of a particle's boundary (lateral pieces included)
    mid = 0.5 * (seg0 + seg1)
    area = np.zeros(n)
    hp = has_particle & (seg_len > 0)
    np.add.at(area, i[hp], 0.5 * seg_len[hp] * ((mid[hp] - ci[hp]) * normal[hp]).sum(1))
    both = hp & (j >= 0)
    cjj = centres[np.maximum(j[both], 0)]
    np.add.at(area, j[both], 0.5 * seg_len[both] * ((mid[both] - cjj) * -normal[both]).sum(1))

    facet_piece = hp & ((j >= 0) | (j == BOTTOM) | (j == TOP))
    # one facet per strut (i, j): its pieces are its two computational points
    key = i[facet_piece] * (n + 4) + (j[facet_piece] + 4)
    # platen struts: several nodes per platen and cell; keep them apart by strut
    strut_id = np.minimum(a_idx, b_idx).ravel() * len(nodes) + np.maximum(a_idx, b_idx).ravel()
    order = np.lexsort((strut_id[facet_piece], key))
    sel = np.flatnonzero(facet_piece)[order]
    sid = strut_id[sel]
    starts = np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]])
    counts = np.diff(np.r_[starts, len(sel)])
    if np.any(counts > 2):
        raise CaseError("classic tessellation: a strut with more than two triangles")
    # hull struts have one triangle: duplicate the piece (two half-weight points)
    first = sel[starts]
    second = np.where(counts == 2, sel[np.minimum(starts + 1, len(sel) - 1)], first)
    w = np.where(counts == 2, 1.0, 0.5)
    pts = np.empty((2 * len(first), 2))
    pts[0::2], pts[1::2] = mid[first], mid[second]
    pn = np.empty_like(pts)
    pn[0::2], pn[1::2] = normal[first], normal[second]
    plen = np.empty(2 * len(first))
    plen[0::2], plen[1::2] = seg_len[first] * w, seg_len[second] * w
    fc = np.column_stack([i[first], j[first]])
    # the facet's end points (section 6-2): the two TriPs (one TriP and EdgeP on the hull)
    fends = np.stack([seg0[first], np.where((counts == 2)[:, None], seg0[second],
                                            seg1[first])], axis=1)
    lij = lij_all[first]
    return Lattice(W, H, centres, area, fc, fends, lij, pts, pn, plen, "classic", spacing,
                   {"n_boundary_nodes": int(len(bnodes)), "n_triangles": int(len(tri)),
                    "pieces": np.stack([seg0[hp], seg1[hp]], axis=1),
                    "piece_cells": np.column_stack([i[hp], j[hp]])})


def _radius(meso: Mesostructure, node: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Ray radius of particle nodes, 0 for boundary nodes."""
    r = np.zeros(node.shape)
    is_p = node < meso.n
    r[is_p] = ray_radius(meso, node[is_p], direction[is_p])
    return r


def _mortar_centroid(meso: Mesostructure, tri: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """Centroid of each triangle minus the particle fans at its corners."""
    p0, p1, p2 = corner[:, 0], corner[:, 1], corner[:, 2]
    cross = (p1 - p0)[:, 0] * (p2 - p0)[:, 1] - (p1 - p0)[:, 1] * (p2 - p0)[:, 0]
    a_tri = 0.5 * np.abs(cross)
    g_tri = (p0 + p1 + p2) / 3.0
    a_sum = a_tri.copy()
    moment = a_tri[:, None] * g_tri
    for k in range(3):
        node = tri[:, k]
        is_p = node < meso.n
        if not np.any(is_p):
            continue
        c = corner[is_p, k]
        u = corner[is_p, (k + 1) % 3] - c
        v = corner[is_p, (k + 2) % 3] - c
        t0 = np.arctan2(u[:, 1], u[:, 0])
        sweep = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(1))
        th = t0[:, None] + sweep[:, None] * np.linspace(0.0, 1.0, FAN + 1)[None, :]
        dirs = np.stack([np.cos(th), np.sin(th)], axis=-1)
        r = ray_radius(meso, np.broadcast_to(node[is_p, None], th.shape), dirs)
        arc = c[:, None, :] + r[..., None] * dirs
        q0, q1 = arc[:, :-1] - c[:, None], arc[:, 1:] - c[:, None]
        da = 0.5 * np.abs(q0[..., 0] * q1[..., 1] - q0[..., 1] * q1[..., 0])
        dg = c[:, None] + (q0 + q1) / 3.0
        a_sum[is_p] -= da.sum(1)
        moment[is_p] -= (da[..., None] * dg).sum(1)
    ok = a_sum > 0.05 * a_tri
    return np.where(ok[:, None], moment / np.where(ok, a_sum, 1.0)[:, None], g_tri)
