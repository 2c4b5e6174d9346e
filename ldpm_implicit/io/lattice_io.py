"""Lattice output: facets.csv, cells.vtu and facets.vtu (meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..tessellation.lattice import Lattice
from ..tessellation.quality import cell_polygons
from .files import write_with

FACETS_HEADER = "i,j,x,y,nx,ny,length,lij"


def write_facets_csv(path: str | Path, lattice: Lattice) -> None:
    """One row per computational point; platen facets have j = -1 (bottom) or -2 (top)."""
    cells = lattice.point_cells
    data = np.column_stack([cells, lattice.point_xy, lattice.point_normal, lattice.point_length,
                            lattice.lij[lattice.point_facet]])
    write_with(path, lambda t: np.savetxt(t, data, delimiter=",", header=FACETS_HEADER,
                                          comments="", fmt=["%d", "%d"] + ["%.10g"] * 6))


def polygon_blocks(lattice: Lattice):
    """Cell polygons as meshio blocks (one block per vertex count): points (n, 3), the
    blocks [("polygon", array)], and the cell ids of each block."""
    blocks: dict[int, list] = {}
    ids: dict[int, list] = {}
    pts, offset = [], 0
    for k, poly in enumerate(cell_polygons(lattice)):
        if len(poly) < 3:
            continue
        pts.append(poly)
        blocks.setdefault(len(poly), []).append(np.arange(offset, offset + len(poly)))
        ids.setdefault(len(poly), []).append(k)
        offset += len(poly)
    points = np.concatenate(pts)
    sizes = sorted(blocks)
    return (np.column_stack([points, np.zeros(len(points))]),
            [("polygon", np.array(blocks[s])) for s in sizes],
            [np.array(ids[s]) for s in sizes])


def write_cells_vtu(path: str | Path, lattice: Lattice) -> None:
    """Cell polygons with cell id, aggregate id (the same: one particle per cell) and area."""
    import meshio

    points, cells, ids = polygon_blocks(lattice)
    cid = [i.astype(float) for i in ids]
    mesh = meshio.Mesh(points, cells, cell_data={"cell_id": cid, "aggregate_id": cid,
                                                 "area": [lattice.cell_area[i] for i in ids]})
    write_with(path, lambda t: mesh.write(str(t)))


def write_facets_vtu(path: str | Path, lattice: Lattice) -> None:
    """Facet pieces as line segments, with facet id, cells i, j and a platen flag."""
    import meshio

    pieces = lattice.info["pieces"]
    pc = lattice.info["piece_cells"]
    keep = pc[:, 1] >= -2          # facets and platen facets; not the free faces
    pieces, pc = pieces[keep], pc[keep]
    pts = np.column_stack([pieces.reshape(-1, 2), np.zeros(2 * len(pieces))])
    lines = np.arange(len(pts)).reshape(-1, 2)
    mesh = meshio.Mesh(pts, [("line", lines)], cell_data={
        "i": [pc[:, 0].astype(float)], "j": [pc[:, 1].astype(float)],
        "platen": [(pc[:, 1] < 0).astype(float)]})
    write_with(path, lambda t: mesh.write(str(t)))
