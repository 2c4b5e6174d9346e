"""Run outputs: displacements of the cells as VTU (meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .lattice_io import polygon_blocks


def write_displacements_vtu(path: str | Path, lattice, q: np.ndarray) -> None:
    """Cell polygons with cell data u, v (mm), theta (rad) and the displacement vector."""
    import meshio

    n = lattice.n_cells
    points, cells, ids = polygon_blocks(lattice)
    u, v, th = q[0:3 * n:3], q[1:3 * n:3], q[2:3 * n:3]
    data = {"u": [u[s] for s in ids], "v": [v[s] for s in ids], "theta": [th[s] for s in ids],
            "displacement": [np.column_stack([u[s], v[s], 0 * u[s]]) for s in ids],
            "cell_id": [s.astype(float) for s in ids]}
    meshio.Mesh(points, cells, cell_data=data).write(str(path))
