"""The mean stress of each cell from its facets' forces (Love-Weber): sigma_c = sym(sum_p
(x_p - x_c) (x) F_p) / A_c over the computational points p of cell c, F_p the force the point
puts on c (MPa). A region's mean stress is the area-weighted mean of its cells'."""

from __future__ import annotations

import numpy as np

from ..tessellation.lattice import Lattice


def cell_stresses(lattice: Lattice, sigma_N: np.ndarray, sigma_T: np.ndarray) -> np.ndarray:
    """(n_cells, 3) (sxx, syy, sxy) in MPa from every point's facet stresses (P,)."""
    n, t = lattice.point_normal, lattice.point_tangent
    L = lattice.point_length
    F = L[:, None] * (sigma_N[:, None] * n + sigma_T[:, None] * t)   # on cell i, from j
    cells = lattice.point_cells
    out = np.zeros((lattice.n_cells, 3))
    for col, sign in ((0, 1.0), (1, -1.0)):
        c = cells[:, col]
        on = c >= 0
        r = lattice.point_xy[on] - lattice.centres[c[on]]
        f = sign * F[on]
        for k, v in enumerate((r[:, 0] * f[:, 0], r[:, 1] * f[:, 1],
                               0.5 * (r[:, 0] * f[:, 1] + r[:, 1] * f[:, 0]))):
            out[:, k] += np.bincount(c[on], v, lattice.n_cells)
    return out / lattice.cell_area[:, None]
