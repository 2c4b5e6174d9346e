"""The continuum around a lattice zone as the mechanics sees it: one stiffness on the
lattice's DOFs, and its field, energy and stresses recovered from the lattice's q."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..tessellation.lattice import BOTTOM, LEFT, RIGHT, TOP, Lattice
from .elastic import (
    CondensedSide,
    ElasticConstants,
    averaging_matrix,
    condense,
    element_strains,
    platen_ties,
    principal_max,
    ties,
)
from .mesh import side_mesh, trim_chain

Intervals = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class ElasticRegion:
    """The condensed continuum of a zone's lattice: ``K`` (n_dofs, n_dofs; N/mm per mm),
    ``sides`` (continuum/elastic.CondensedSide, the left's then the right's), ``constants``,
    ``offset`` (mm: the zone's x = the specimen's x - offset), ``bodies``: the cell ids of
    its bearings' bodies (``bearing_bodies``: not particles; their rotations are held),
    ``averaging``: per side, elastic.averaging_matrix of its stress measure."""

    K: sp.csr_matrix
    sides: tuple[CondensedSide, ...]
    constants: ElasticConstants
    offset: float = 0.0
    bodies: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    averaging: tuple = ()

    def force(self, q: np.ndarray) -> np.ndarray:
        """(n_dofs,) its internal force on the lattice's DOFs."""
        return self.K @ q

    def energy(self, q: np.ndarray) -> float:
        """Its stored energy (N mm per mm), exact: 1/2 q^T K q."""
        return 0.5 * float(q @ (self.K @ q))

    def fields(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per side, the nodes' displacements (n, 2; mm) and the elements' stresses (t, 3:
        sxx, syy, sxy; MPa)."""
        C = self.constants.matrix()
        out = []
        for s in self.sides:
            u = s.displacements(q)
            out.append((u, element_strains(s.mesh, u) @ C.T))
        return out

    def stresses(self, q: np.ndarray) -> list[np.ndarray]:
        """Per side, (t, 3) element stresses (sxx, syy, sxy; MPa)."""
        return [sigma for _, sigma in self.fields(q)]

    def max_principal(self, q: np.ndarray) -> float:
        """MPa: the largest principal stress over its elements of the stress averaged as
        ``averaging`` says (the zone's measure; one element's own, without it). Measured on
        a D = 215 mm beam: the thin elements between the face and the shared centres carried
        1.0 MPa at the first step where the averaged measure was 0.46."""
        sig = self.stresses(q)
        if self.averaging:
            sig = [A @ s for A, s in zip(self.averaging, sig)]
        return max(float(principal_max(s).max()) for s in sig)

    @property
    def n_nodes(self) -> int:
        """Its own nodes (not those it shares with the cells)."""
        return int(sum((s.mesh.cell < 0).sum() for s in self.sides))

    @property
    def n_elements(self) -> int:
        return int(sum(len(s.mesh.triangles) for s in self.sides))


def surround(lattice: Lattice, length: float, offset: float, constants: ElasticConstants,
             supports: Intervals = (), size: float | None = None, top: Intervals = (),
             platens: tuple[bool, bool] = (False, False), radius: float | None = None
             ) -> Lattice:
    """The zone ``lattice`` (a strip tessellated alone, at x = ``offset`` in a specimen of
    ``length``, mm) completed to the whole specimen by a continuum (``Lattice.continuum``):
    one side's mesh left of it, one right (none where the strip reaches the end), elements
    ``size`` mm along their rows (default: the strip's mean cell size); the chain cells'
    facets trimmed (mesh.trim_chain); the face nodes under the bearing strips ``supports``
    (bottom) and ``top`` (specimen x ranges) on bearing bodies (``bearing_bodies``), or,
    ``platens`` (bottom, top), every node of the bottom (top) face on a frictionless
    platen (elastic.platen_ties: a specimen between platens). ``radius`` (mm): of the
    continuum's stress measure (ElasticRegion.max_principal; None: its own elements')."""
    if size is None:
        size = float(np.sqrt(lattice.cell_area.mean()))
    zone_bottom = tuple((lo - offset, hi - offset) for lo, hi in supports)
    zone_top = tuple((lo - offset, hi - offset) for lo, hi in top)
    breaks = tuple(x for lo, hi in (*zone_bottom, *zone_top) for x in (lo, 0.5 * (lo + hi), hi))
    meshes = []
    for side, end in ((LEFT, -offset), (RIGHT, length - offset)):
        if (side == LEFT and offset <= 0) or (side == RIGHT and end <= lattice.width):
            continue
        meshes.append((side, side_mesh(lattice, side, end, size, breaks)))
    trimmed = lattice
    for side, _ in meshes:
        trimmed = trim_chain(trimmed, side)
    out, meshes, bodies = bearing_bodies(trimmed, meshes, zone_bottom, zone_top)
    n_dofs = 3 * (out.n_cells + 2)
    K = sp.csr_matrix((n_dofs, n_dofs))
    sides = []
    for _, mesh in meshes:
        tie_list = ties(mesh, out.centres) + platen_ties(mesh, out.n_cells,
                                                         0.5 * lattice.width, *platens)
        Kc, condensed = condense(mesh, constants, tie_list, n_dofs)
        K = K + Kc
        sides.append(condensed)
    K = K.tocsr()
    K.sum_duplicates()
    K.sort_indices()
    averaging = tuple(averaging_matrix(s.mesh, radius) for s in sides) if radius else ()
    return replace(out, continuum=ElasticRegion(K, tuple(sides), constants, offset, bodies,
                                                averaging))


def bearing_bodies(lattice: Lattice, meshes, bottom: Intervals, top: Intervals):
    """The continuum's nodes under the bearing strips ``bottom`` (on y = 0) and ``top`` (on
    y = H; x ranges in the zone's coordinates) each on a body of its own appended to the
    lattice's cells, joined to the platen by two of the lattice's bearing points (at the
    node: normal across the plate, the node's share of the strip as their length, l_ij the
    mean of the zone's own bearing facets'), so that the scene's bearing law holds there
    as under the zone (frictionless, no tension: the beam's end turns on the plate's inner
    edge as it does on the lattice's; a plate holding the nodes clamped the beam's ends,
    and a D = 93 mm beam cracked through carried twice its peak again). A body's rotation
    moves nothing (build_model holds it). Returns (lattice, meshes with those nodes shared,
    the bodies' cell ids).

    Its cost: Newton's steps on the coupled beams failed after their peak in 5 of the
    benchmark's 54 runs (the residual unchanged as the step was halved to 1e-8), and the one
    run tried again with these contacts bilateral finished (its ends then clamped: its load
    rose again in the tail); one rigid block per strip on the same points failed alike."""
    n0 = lattice.n_cells
    platen = lattice.facet_cells[:, 1] < 0
    # (l_ij / 10 made them 10 x stiffer, and the elastic beams of the test 3-6 % stiffer)
    l_b = (float(lattice.lij[platen].mean()) if np.any(platen)
           else 0.5 * float(np.sqrt(lattice.cell_area.mean())))
    centres, area, cells, ends, lij, xy, normal, length = [], [], [], [], [], [], [], []
    out_meshes = []
    for side, mesh in meshes:
        cell = mesh.cell.copy()
        for face, strips, body, y in ((mesh.bottom, bottom, BOTTOM, 0.0),
                                      (mesh.top, top, TOP, lattice.height)):
            on = np.flatnonzero(face & (mesh.cell < 0))
            if on.size == 0:
                continue
            x = mesh.points[on, 0]
            order = np.argsort(x)
            on, x = on[order], x[order]
            mid = np.concatenate([[x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]]])
            for lo, hi in strips:
                share = np.minimum(mid[1:], hi) - np.maximum(mid[:-1], lo)
                under = np.flatnonzero(share > 1e-9 * max(hi - lo, 1e-300))
                for k in under:
                    a, b = max(mid[k], lo), min(mid[k + 1], hi)
                    cell[on[k]] = n0 + len(centres)
                    centres.append((x[k], y))
                    area.append((b - a) * l_b)
                    cells.append((n0 + len(centres) - 1, body))
                    seg = [(a, y), (b, y)] if body == BOTTOM else [(b, y), (a, y)]
                    ends.append(seg)
                    lij.append(l_b)
                    xy += [(x[k], y), (x[k], y)]
                    normal += [(0.0, -1.0 if body == BOTTOM else 1.0)] * 2
                    length += [0.5 * (b - a)] * 2
        out_meshes.append((side, replace(mesh, cell=cell)))
    if not centres:
        return lattice, out_meshes, np.zeros(0, dtype=np.int64)
    out = replace(
        lattice, centres=np.concatenate([lattice.centres, centres]),
        cell_area=np.concatenate([lattice.cell_area, area]),
        facet_cells=np.concatenate([lattice.facet_cells, cells]),
        facet_ends=np.concatenate([lattice.facet_ends, ends]),
        lij=np.concatenate([lattice.lij, lij]),
        point_xy=np.concatenate([lattice.point_xy, xy]),
        point_normal=np.concatenate([lattice.point_normal, normal]),
        point_length=np.concatenate([lattice.point_length, length]),
        info={**lattice.info, "bearing_bodies": len(centres)})
    return out, out_meshes, np.arange(n0, n0 + len(centres))
