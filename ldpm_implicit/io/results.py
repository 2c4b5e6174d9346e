"""Run outputs: displacements of the cells as VTU (meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import write_text, write_with
from .lattice_io import polygon_blocks


def write_displacements_vtu(path: str | Path, lattice, q: np.ndarray, blocks=None) -> None:
    """Cell polygons with cell data u, v (mm), theta (rad) and the displacement vector;
    ``blocks``: lattice_io.polygon_blocks(lattice), when drawn already (a time series)."""
    import meshio

    n = lattice.n_cells
    points, cells, ids = blocks if blocks is not None else polygon_blocks(lattice)
    u, v, th = q[0:3 * n:3], q[1:3 * n:3], q[2:3 * n:3]
    data = {"u": [u[s] for s in ids], "v": [v[s] for s in ids], "theta": [th[s] for s in ids],
            "displacement": [np.column_stack([u[s], v[s], 0 * u[s]]) for s in ids],
            "cell_id": [s.astype(float) for s in ids]}
    mesh = meshio.Mesh(points, cells, cell_data=data)
    write_with(path, lambda t: mesh.write(str(t)))


def facet_fields(model, lattice, state) -> dict[str, np.ndarray]:
    """Per computational point: crack opening w = l_ij <eps_N - sigma_N / E0> (mm, in tension:
    the inelastic opening), tensile damage (0..1), sigma_N, sigma_T (MPa) and the shear slip
    l_ij eps_T_slip (mm: the inelastic shear displacement of the last step in compression)."""
    from ..mechanics.facet_law import tensile_damage

    p = model.params
    lij = lattice.lij[lattice.point_facet]
    opening = np.where(state.eps_N > 0, lij * np.maximum(state.eps_N - state.sigma_N / p.E0, 0),
                       0.0)
    return {"crack_opening": opening, "damage": tensile_damage(p, model.const, state),
            "sigma_N": state.sigma_N, "sigma_T": state.sigma_T, "slip": lij * state.eps_T_slip}


def write_facet_fields_vtu(path: str | Path, lattice, fields: dict[str, np.ndarray]) -> None:
    """The half-facet of each computational point as a line cell, with the point fields."""
    import meshio

    segs = lattice.half_segments()
    pts = np.column_stack([segs.reshape(-1, 2), np.zeros(2 * len(segs))])
    lines = np.arange(len(pts)).reshape(-1, 2)
    mesh = meshio.Mesh(pts, [("line", lines)],
                       cell_data={k: [np.asarray(v, dtype=float)] for k, v in fields.items()})
    write_with(path, lambda t: mesh.write(str(t)))


def write_pvd(path: str | Path, entries: list[tuple[float, str]]) -> None:
    """A ParaView collection of (time, file) entries."""
    rows = "\n".join(f'    <DataSet timestep="{t:.10g}" part="0" file="{f}"/>'
                     for t, f in entries)
    write_text(path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
               f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")


def write_continuum_vtu(path: str | Path, region, q: np.ndarray) -> None:
    """The continuum around a zone (continuum/region.ElasticRegion) for the lattice's q:
    its triangles (the zone's coordinates, both sides), the nodes' displacement (mm) and
    the elements' sxx, syy, sxy and largest principal stress s1 (MPa)."""
    import meshio

    from ..continuum.elastic import principal_max

    points, tris, disp, stress, off = [], [], [], [], 0
    for side, (u, s) in zip(region.sides, region.fields(q)):
        points.append(side.mesh.points)
        tris.append(side.mesh.triangles + off)
        disp.append(u)
        stress.append(s)
        off += side.mesh.n_nodes
    sigma = np.concatenate(stress)
    pts = np.concatenate(points)
    d = np.concatenate(disp)
    mesh = meshio.Mesh(np.column_stack([pts, np.zeros(len(pts))]),
                       [("triangle", np.concatenate(tris))],
                       point_data={"displacement": np.column_stack([d, np.zeros(len(d))])},
                       cell_data={"sxx": [sigma[:, 0]], "syy": [sigma[:, 1]],
                                  "sxy": [sigma[:, 2]], "s1": [principal_max(sigma)]})
    write_with(path, lambda t: mesh.write(str(t)))
