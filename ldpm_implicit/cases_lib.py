"""Set-ups for tests and the stability map: the softening chain, a notch, a band gauge
(the case-file scenes are in scenes/)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .mechanics.facet_law import TensionConstants
from .mechanics.loading import Loading
from .mechanics.model import Model, build_model, force_controlled
from .mechanics.params import FacetParams
from .tessellation.lattice import Lattice


@dataclass(frozen=True)
class Chain:
    """n LDPM facets in series (strut s, width b, mm) between two platens; facet ``weak``
    has its tensile strength scaled by ``weakness``. Closed form in docs/stability.md."""

    n: int
    s: float = 5.0
    b: float = 10.0
    weakness: float = 0.95

    @property
    def weak(self) -> int:
        return self.n // 2

    @property
    def height(self) -> float:
        return (self.n + 1) * self.s

    def lattice(self) -> Lattice:
        n, s, b = self.n, self.s, self.b
        ys = (np.arange(n + 1) + 0.5) * s
        centres = np.column_stack([np.full(n + 1, 0.5 * b), ys])
        cells = [(k, k + 1) for k in range(n)] + [(0, -1), (n, -2)]
        y_f = np.concatenate([ys[:-1] + 0.5 * s, [0.0, self.height]])
        lij = np.concatenate([np.full(n, s), [0.5 * s, 0.5 * s]])
        ends = np.stack([np.column_stack([np.zeros_like(y_f), y_f]),
                         np.column_stack([np.full_like(y_f, b), y_f])], axis=1)
        normal = np.tile([0.0, 1.0], (len(y_f), 1))
        normal[n] = [0.0, -1.0]                  # to the bottom platen
        pts = np.repeat(ends[:, 0], 2, axis=0)
        pts[:, 0] = np.tile([0.25 * b, 0.75 * b], len(y_f))
        return Lattice(b, self.height, centres, np.full(n + 1, b * s), np.array(cells), ends,
                       lij, pts, np.repeat(normal, 2, axis=0), np.full(2 * len(y_f), 0.5 * b))

    def model(self, params: FacetParams | None = None) -> Model:
        p = params or FacetParams()
        m = force_controlled(build_model(self.lattice(), p, Loading("tension", "bonded")))
        sig = m.const.sigma_t.copy()
        sig[2 * self.weak:2 * self.weak + 2] *= self.weakness
        return replace(m, const=TensionConstants(sig, m.const.H_t))

    def closed_form(self, params: FacetParams, sigma: np.ndarray, softening: np.ndarray):
        """Platen displacement (mm) at stress sigma (MPa) on the rising (softening = False) or
        the softening branch: delta = n s sigma/E0 + s eps_w(sigma)."""
        p = params
        m = self.model(p)
        s_w = m.const.sigma_t[2 * self.weak]
        H = m.const.H_t[2 * self.weak]
        eps_w = np.where(softening, s_w / p.E0 + s_w / H * np.log(s_w / np.maximum(sigma,
                                                                                      1e-300)),
                         sigma / p.E0)
        return self.n * self.s * sigma / p.E0 + self.s * eps_w


def remove_facets(lattice: Lattice, remove: np.ndarray) -> Lattice:
    """The lattice without the facets flagged in ``remove`` (e.g. a notch)."""
    keep = ~np.asarray(remove, bool)
    pk = np.repeat(keep, 2)
    return replace(lattice, facet_cells=lattice.facet_cells[keep],
                   facet_ends=lattice.facet_ends[keep], lij=lattice.lij[keep],
                   point_xy=lattice.point_xy[pk], point_normal=lattice.point_normal[pk],
                   point_length=lattice.point_length[pk])


def notch(lattice: Lattice, depth: float, y: float | None = None) -> np.ndarray:
    """Facets crossing the line y (default mid-height) from x = 0 to x = depth."""
    y = 0.5 * lattice.height if y is None else y
    a, b = lattice.facet_ends[:, 0], lattice.facet_ends[:, 1]
    crosses = (a[:, 1] - y) * (b[:, 1] - y) < 0
    t = (y - a[:, 1]) / np.where(b[:, 1] != a[:, 1], b[:, 1] - a[:, 1], 1.0)
    x_cross = a[:, 0] + t * (b[:, 0] - a[:, 0])
    return crosses & (x_cross < depth) & (lattice.facet_cells[:, 1] >= 0)


def band_gauge(lattice: Lattice, y: float, band: float, x_max: float | None = None,
               component: int = 1) -> np.ndarray:
    """DOF combination: mean displacement (component 0: u, 1: v) of the cells in the band
    above y minus the band below (within x <= x_max): an extensometer across y."""
    c = lattice.centres
    xm = np.inf if x_max is None else x_max
    above = (c[:, 1] > y) & (c[:, 1] < y + band) & (c[:, 0] <= xm)
    below = (c[:, 1] < y) & (c[:, 1] > y - band) & (c[:, 0] <= xm)
    g = np.zeros(3 * (lattice.n_cells + 2))
    if above.any() and below.any():
        g[3 * np.flatnonzero(above) + component] = 1.0 / above.sum()
        g[3 * np.flatnonzero(below) + component] -= 1.0 / below.sum()
    return g
