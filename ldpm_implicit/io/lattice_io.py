"""Lattice output: facets.csv, cells.vtu and facets.vtu (meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..tessellation.lattice import Lattice
from ..tessellation.quality import cell_polygons

FACETS_HEADER = "i,j,x,y,nx,ny,length,lij"


def write_facets_csv(path: str | Path, lattice: Lattice) -> None:
    """One row per computational point; platen facets have j = -1 (bottom) or -2 (top)."""
    cells = lattice.point_cells
    data = np.column_stack([cells, lattice.point_xy, lattice.point_normal, lattice.point_length,
                            lattice.lij[lattice.point_facet]])
    np.savetxt(path, data, delimiter=",", header=FACETS_HEADER, comments="",
               fmt=["%d", "%d"] + ["%.10g"] * 6)


def write_cells_vtu(path: str | Path, lattice: Lattice) -> None:
    """Cell polygons with cell id, aggregate id (the same: one particle per cell) and area."""
    import meshio

    polys = cell_polygons(lattice)
    points, blocks, ids = [], {}, {}
    offset = 0
    for k, poly in enumerate(polys):
        if len(poly) < 3:
            continue
        points.append(poly)
        blocks.setdefault(len(poly), []).append(np.arange(offset, offset + len(poly)))
        ids.setdefault(len(poly), []).append(k)
        offset += len(poly)
    pts = np.concatenate(points)
    pts = np.column_stack([pts, np.zeros(len(pts))])
    sizes = sorted(blocks)
    cells = [("polygon", np.array(blocks[s])) for s in sizes]
    cid = [np.array(ids[s], dtype=float) for s in sizes]
    area = [lattice.cell_area[np.array(ids[s])] for s in sizes]
    meshio.Mesh(pts, cells, cell_data={"cell_id": cid, "aggregate_id": cid,
                                       "area": area}).write(str(path))


def write_facets_vtu(path: str | Path, lattice: Lattice) -> None:
    """Facet pieces as line segments, with facet id, cells i, j and a platen flag."""
    import meshio

    pieces = lattice.info["pieces"]
    pc = lattice.info["piece_cells"]
    keep = pc[:, 1] >= -2          # facets and platen facets; not the free faces
    pieces, pc = pieces[keep], pc[keep]
    pts = np.column_stack([pieces.reshape(-1, 2), np.zeros(2 * len(pieces))])
    lines = np.arange(len(pts)).reshape(-1, 2)
    meshio.Mesh(pts, [("line", lines)], cell_data={
        "i": [pc[:, 0].astype(float)], "j": [pc[:, 1].astype(float)],
        "platen": [(pc[:, 1] < 0).astype(float)]}).write(str(path))
