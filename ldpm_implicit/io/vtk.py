"""VTU output through meshio (imported here only, at the boundary)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry.placement import Mesostructure
from ..geometry.superellipse import boundary
from .files import write_with


def write_mesostructure_vtu(path: str | Path, meso: Mesostructure, n_vertices: int = 64) -> None:
    """Particles as polygons with cell data id, a, b, m, angle (mm, rad)."""
    import meshio

    pts = boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, n_vertices)
    points = np.column_stack([pts.reshape(-1, 2), np.zeros(pts.shape[0] * n_vertices)])
    cells = np.arange(points.shape[0]).reshape(meso.n, n_vertices)
    data = {"id": np.arange(meso.n), "a": meso.a, "b": meso.b, "m": meso.m,
            "angle": meso.angle, "area": meso.areas}
    mesh = meshio.Mesh(points, [("polygon", cells)],
                       cell_data={k: [np.asarray(v, dtype=float)] for k, v in data.items()})
    write_with(path, lambda t: mesh.write(str(t)))
