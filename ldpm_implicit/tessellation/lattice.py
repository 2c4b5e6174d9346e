"""The lattice: cells and facets, shared by both tessellations and by the mechanics.

Cells are the particles (index 0..N-1, centre = particle centre). Facets join two cells, or a
cell and a platen: platens have the negative ids BOTTOM = -1 and TOP = -2 and are rigid bodies
whose reference points are the centres of the specimen's bottom and top edges.

Each facet has two computational points (paper Fig. 5b); per point we store its own normal and
tangent, because the classic tessellation's two halves of a facet are not collinear.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

BOTTOM, TOP = -1, -2
LEFT, RIGHT = -3, -4   # free lateral faces: they close cells but carry no facets


@dataclass(frozen=True)
class Lattice:
    """Cells and facets of a tessellated specimen (mm).

    centres (N, 2), cell_area (N,): the cells.
    facet_cells (F, 2): cells i, j of each facet, j = BOTTOM/TOP for platen facets (i >= 0).
    facet_ends (F, 2, 2): end points P_i, P_j of the contact segment (section 6-2 of the paper).
    lij (F,): strut length; for a platen facet the distance from the centre to the platen,
    i.e. half the strut to the cell's mirror image (the same strain as a symmetry plane).
    point_facet (P,): facet of each computational point (P = 2F, points 2f and 2f + 1).
    point_xy, point_normal, point_tangent (P, 2): n unit from the i side to the j side,
    t = n rotated by +90 degrees; point_length (P,): the half-segment length it carries.
    continuum: None when the lattice is the whole specimen; else the elastic continuum
    around it (continuum/region.ElasticRegion): the lattice is a zone of the specimen.
    """

    width: float
    height: float
    centres: np.ndarray
    cell_area: np.ndarray
    facet_cells: np.ndarray
    facet_ends: np.ndarray
    lij: np.ndarray
    point_xy: np.ndarray
    point_normal: np.ndarray
    point_length: np.ndarray
    method: str = "grid"
    spacing: float = 0.0
    info: dict = field(default_factory=dict, compare=False)
    continuum: object | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "facet_cells", np.asarray(self.facet_cells, dtype=np.int64))
        for name in ("centres", "cell_area", "facet_ends", "lij", "point_xy", "point_normal",
                     "point_length"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @property
    def n_cells(self) -> int:
        return len(self.centres)

    @property
    def n_facets(self) -> int:
        return len(self.facet_cells)

    @property
    def point_facet(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_facets), 2)

    @property
    def point_cells(self) -> np.ndarray:
        return self.facet_cells[self.point_facet]

    @property
    def point_tangent(self) -> np.ndarray:
        n = self.point_normal
        return np.column_stack([-n[:, 1], n[:, 0]])

    @property
    def platen(self) -> np.ndarray:
        """True for platen facets."""
        return self.facet_cells[:, 1] < 0

    def platen_reference(self) -> dict[int, np.ndarray]:
        return {BOTTOM: np.array([0.5 * self.width, 0.0]),
                TOP: np.array([0.5 * self.width, self.height])}

    def other_centre(self) -> np.ndarray:
        """Centre of cell j per facet; for a platen facet, the foot of the normal on it."""
        i, j = self.facet_cells.T
        c = self.centres[i].copy()
        inner = j >= 0
        c[inner] = self.centres[j[inner]]
        c[j == BOTTOM, 1] = 0.0
        c[j == TOP, 1] = self.height
        return c

    def half_segments(self) -> np.ndarray:
        """(P, 2, 2): the straight half-facet each computational point stands for."""
        a = 0.5 * self.point_length[:, None] * self.point_tangent
        return np.stack([self.point_xy - a, self.point_xy + a], axis=1)

    def facet_length(self) -> np.ndarray:
        """Length of each facet: the sum of its two computational points' half-lengths."""
        return self.point_length.reshape(-1, 2).sum(axis=1)
