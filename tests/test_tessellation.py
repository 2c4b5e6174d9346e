"""Tessellation (paper sections 2 and 4): partition, containment, facet geometry, convergence."""

import re

import numpy as np
import pytest
from conftest import PAPER_FAMILIES
from scipy.spatial import Delaunay

from ldpm_implicit.config import parse_case
from ldpm_implicit.errors import CaseError
from ldpm_implicit.geometry import Mesostructure, generate_mesostructure
from ldpm_implicit.tessellation import classic_tessellation, grid_tessellation, tessellate
from ldpm_implicit.tessellation.grid import array_edges, array_triangles, triangular_array
from ldpm_implicit.tessellation.lattice import BOTTOM, TOP
from ldpm_implicit.tessellation.quality import closure, containment

# the six paper specimens generated and tessellated once, on one worker (conftest.py)
pytestmark = pytest.mark.xdist_group("paper_families")


@pytest.fixture(scope="module")
def paper_lattices(paper_mesostructures):
    out = {}
    for fam in PAPER_FAMILIES:
        case, meso = paper_mesostructures[fam]
        out[fam] = (meso, tessellate(case, meso), tessellate(case, meso, "classic"))
    return out


def test_index_triangulation_is_the_delaunay_of_the_array():
    x, y, nr, nc = triangular_array(7.0, 6.0, 1.0)
    mine = np.sort(array_triangles(nr, nc), axis=1)
    ref = np.sort(Delaunay(np.column_stack([x, y])).simplices, axis=1)
    mine_set, ref_set = {tuple(t) for t in mine}, {tuple(t) for t in ref}
    assert mine_set <= ref_set
    # Delaunay adds only slivers filling the notches of the staggered side columns
    col = np.arange(nr * nc) % nc
    for t in ref_set - mine_set:
        assert np.all(col[list(t)] == 0) or np.all(col[list(t)] == nc - 1)
    tri_edges = np.concatenate([mine[:, [0, 1]], mine[:, [1, 2]], mine[:, [0, 2]]])
    edges = np.sort(array_edges(nr, nc), axis=1)
    assert {tuple(e) for e in tri_edges} == {tuple(e) for e in edges}
    # near-equilateral: every edge within 1 % of the spacing
    d = np.hypot(x[edges[:, 0]] - x[edges[:, 1]], y[edges[:, 0]] - y[edges[:, 1]])
    assert np.all(np.abs(d - 1.0) < 0.01 + 0.07)   # rows stretched to hit y = 0 and y = H


@pytest.mark.parametrize("family", PAPER_FAMILIES)
def test_cell_areas_sum_to_specimen(paper_lattices, family):
    meso, grid, _ = paper_lattices[family]
    assert abs(grid.cell_area.sum() / (meso.width * meso.height) - 1) < 0.002
    # every cell holds its aggregate
    assert np.all(grid.cell_area > meso.areas)


@pytest.mark.parametrize("family", PAPER_FAMILIES)
def test_containment_grid_versus_classic(paper_lattices, family, capsys):
    meso, grid, classic = paper_lattices[family]
    cg, cc = containment(grid, meso), containment(classic, meso)
    assert cg.min() >= 0.995, f"{np.sum(cg < 0.995)} aggregates below 99.5 %"
    with capsys.disabled():
        print(f"\n{family}: containment grid min {cg.min():.3f} mean {cg.mean():.4f}; "
              f"classic min {cc.min():.3f} mean {cc.mean():.4f}; "
              f"sum(L l)/2A grid {closure(grid):.3f} classic {closure(classic):.3f}")
    if family in ("ellipses_3", "rectangles_3"):
        assert cc.mean() < cg.mean() - 0.03 and cc.min() < 0.6


@pytest.mark.parametrize("method", ["grid", "classic"])
@pytest.mark.parametrize("family", ["circles", "ellipses_3", "rectangles_3"])
def test_facet_geometry(paper_lattices, family, method):
    meso, grid, classic = paper_lattices[family]
    lat = grid if method == "grid" else classic
    fc = lat.facet_cells
    inner = fc[:, 1] >= 0
    if method == "grid":   # one facet per neighbouring pair (and per cell and platen)
        keys = fc[:, 0] * (lat.n_cells + 4) + fc[:, 1]
        assert len(np.unique(keys)) == len(keys)
        assert np.all(fc[inner, 0] < fc[inner, 1])
    # n . (c_j - c_i) > 0 at every computational point (platens: the foot on the platen;
    # the classic platen struts end at boundary nodes instead, so only its inner facets)
    d = (lat.other_centre() - lat.centres[fc[:, 0]])[lat.point_facet]
    check = np.ones(len(d), bool) if method == "grid" else inner[lat.point_facet]
    assert np.all((lat.point_normal * d).sum(1)[check] > 0)
    assert np.allclose(np.hypot(*lat.point_normal.T), 1.0)
    # each point on its piece, the two half-lengths make the facet
    pieces = lat.info["pieces"]
    if method == "grid":
        per = pieces[:4 * lat.n_facets].reshape(lat.n_facets, 4, 2, 2)
        poly_len = np.hypot(*(per[:, :, 1] - per[:, :, 0]).transpose(2, 0, 1)).sum(1)
        assert np.allclose(lat.facet_length(), poly_len, rtol=1e-12)
        straight = np.all(np.abs(np.cross(per[:, :, 1] - per[:, :, 0],
                                          (lat.facet_ends[:, 1] - lat.facet_ends[:, 0])[:, None]))
                          < 1e-9, axis=1)
        chord = np.hypot(*(lat.facet_ends[:, 1] - lat.facet_ends[:, 0]).T)
        assert np.allclose(lat.facet_length()[straight], chord[straight], rtol=1e-9)
        dist = _distance_to_polyline(lat.point_xy, np.repeat(per, 2, axis=0))
        assert dist.max() < 1e-9
    # platen facets lie on the platen for the grid (y = 0 or H)
    if method == "grid":
        bottom, top = fc[:, 1] == BOTTOM, fc[:, 1] == TOP
        assert np.allclose(lat.facet_ends[bottom][..., 1], 0.0)
        assert np.allclose(lat.facet_ends[top][..., 1], meso.height)
        assert bottom.sum() > 10 and top.sum() > 10
    assert np.all(lat.lij > 0)


def _distance_to_polyline(p, polylines):
    a, b = polylines[:, :, 0], polylines[:, :, 1]
    ab = b - a
    t = np.clip(((p[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    q = a + t[..., None] * ab
    return np.hypot(*(p[:, None] - q).transpose(2, 0, 1)).min(axis=1)


def _small_meso(seed=3):
    case = parse_case({"seed": seed, "specimen": {"width": 40.0, "height": 40.0},
                       "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.35,
                                      "elongation": {"mean": 2.0}}})
    return generate_mesostructure(case)[0]


def test_convergence_of_facet_length_and_cell_areas():
    meso = _small_meso()
    hs = np.array([0.4, 0.2, 0.1, 0.05])
    lats = [grid_tessellation(meso, h) for h in hs]
    length = np.array([lat.facet_length().sum() for lat in lats])
    area = np.array([lat.cell_area for lat in lats])
    e_len = np.abs(length[:-1] - length[-1]) / length[-1]
    e_area = np.abs(area[:-1] - area[-1]).sum(1) / area[-1].sum()
    rate_len = np.polyfit(np.log(hs[:-1]), np.log(e_len), 1)[0]
    rate_area = np.polyfit(np.log(hs[:-1]), np.log(e_area), 1)[0]
    assert rate_len >= 0.8 and rate_area >= 0.8, (rate_len, rate_area)
    assert len({lat.n_facets for lat in lats}) == 1   # the same topology at every spacing


def _meso(xs, ys, rs, w=20.0, h=20.0):
    xs, ys, rs = (np.asarray(v, dtype=float) for v in (xs, ys, rs))
    n = len(xs)
    return Mesostructure(w, h, xs, ys, rs, rs, np.full(n, 2.0), np.zeros(n), np.zeros(n, int),
                         rs, rs)


def test_one_particle_owns_the_specimen():
    lat = grid_tessellation(_meso([10.0], [10.0], [3.0]), 0.25)
    assert lat.n_cells == 1
    assert set(lat.facet_cells[:, 1]) == {BOTTOM, TOP}
    assert np.isclose(lat.cell_area[0], 400.0)
    assert np.allclose(lat.lij, 10.0)


def test_two_touching_particles():
    lat = grid_tessellation(_meso([6.0, 14.0], [10.0, 10.0], [4.0, 4.0]), 0.2)
    inner = lat.facet_cells[:, 1] >= 0
    assert inner.sum() == 1
    f = np.flatnonzero(inner)[0]
    assert np.allclose(lat.facet_ends[f, :, 0], 10.0, atol=0.2)   # the contact plane x = 10
    assert np.allclose(lat.point_normal[2 * f:2 * f + 2], [1.0, 0.0], atol=0.05)
    assert np.isclose(lat.lij[f], 8.0)


def test_particle_touching_the_outline():
    lat = grid_tessellation(_meso([5.0, 14.0], [3.0, 12.0], [3.0, 4.0]), 0.2)
    assert abs(lat.cell_area.sum() - 400.0) < 1e-9
    bottom = (lat.facet_cells[:, 0] == 0) & (lat.facet_cells[:, 1] == BOTTOM)
    assert bottom.any()
    assert np.allclose(lat.lij[bottom], 3.0)


def test_spacing_larger_than_particles_is_a_clear_error():
    # a small particle ringed by four large ones, gaps far below the spacing
    meso = _meso([10.0, 10.0, 5.4, 14.6, 10.0], [5.4, 14.6, 10.0, 10.0, 10.0],
                 [4.0, 4.0, 4.0, 4.0, 0.3])
    with pytest.raises(CaseError, match=r"\[tessellation\] spacing"):
        grid_tessellation(meso, 5.0)


def test_a_spacing_that_leaves_a_particle_without_points_is_refused(tmp_path, capsys):
    """The rule: every particle must own a grid point. A 0.1 mm particle at the centre of a
    grid triangle whose corners lie by two large particles' outlines owns none at h = 3 mm
    (one line naming the key and the bound); below that bound the same mesostructure
    tessellates with every cell owning area."""
    from ldpm_implicit.cli import main

    meso = _meso([10.5, 10.5, 10.5], [5.0, 16.0, 10.83], [4.9, 3.4, 0.05])
    with pytest.raises(CaseError, match=r"\[tessellation\] spacing = 3: particle 2") as err:
        grid_tessellation(meso, 3.0)
    bound = float(re.search(r"spacing below ([0-9.]+) mm", str(err.value)).group(1))
    assert bound == pytest.approx(0.05)
    lat = grid_tessellation(meso, 0.9 * bound)
    assert lat.n_cells == 3 and np.all(lat.cell_area > 0)
    # through the case file: one line naming the key, exit 2
    path = tmp_path / "c.toml"
    path.write_text("seed = 1\n[specimen]\nwidth = 40.0\nheight = 40.0\n[aggregates]\n"
                    "d_min = 2.0\nd_max = 8.0\nfraction = 0.3\n[tessellation]\nspacing = 6.0\n")
    assert main(["tessellate", str(path), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[tessellation] spacing = 6" in err
    assert not (tmp_path / "o" / "facets.csv").exists()


def test_classic_edgep_halves_the_mortar_of_each_strut():
    rs = np.array([2.0, 1.0, 1.5, 2.5])
    meso = _meso([5.0, 15.0, 10.0, 9.0], [6.0, 6.0, 14.0, 2.5], rs)
    lat = classic_tessellation(meso, node_spacing=10.0)
    assert lat.n_cells == 4
    pieces, cells = lat.info["pieces"], lat.info["piece_cells"]
    inner = cells[:, 1] >= 0
    ci, cj = lat.centres[cells[inner, 0]], lat.centres[cells[inner, 1]]
    edgep = pieces[inner, 1]
    L = np.hypot(*(cj - ci).T)
    along = ((edgep - ci) * (cj - ci)).sum(1) / L
    ri, rj = rs[cells[inner, 0]], rs[cells[inner, 1]]
    assert np.allclose(along, ri + 0.5 * (L - ri - rj))
    off = np.abs(np.cross(edgep - ci, (cj - ci) / L[:, None]))
    assert np.allclose(off, 0.0, atol=1e-12)
    assert inner.sum() >= 6      # several struts, each with its two pieces


def test_tessellate_cli_outputs(tmp_path):
    import json

    import meshio

    from ldpm_implicit.cli import main
    from ldpm_implicit.io.plots import is_png

    path = tmp_path / "c.toml"
    path.write_text("seed = 2\n[specimen]\nwidth = 40.0\nheight = 60.0\n[aggregates]\n"
                    "d_min = 4.0\nd_max = 8.0\nfraction = 0.3\n[aggregates.elongation]\n"
                    "mean = 2.5\n")
    out = tmp_path / "o"
    assert main(["generate", str(path), "-o", str(out), "-q"]) == 0
    assert main(["tessellate", str(path), "-o", str(out), "--compare", "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    t = s["tessellation"]
    for key in ("spacing_mm", "n_points", "n_cells", "n_facets", "total_cell_area_mm2",
                "containment_min"):
        assert key in t
    assert t["spacing_mm"] == 0.4 and "compare" in s
    rows = np.loadtxt(out / "facets.csv", delimiter=",", skiprows=1)
    assert (out / "facets.csv").read_text().splitlines()[0] == "i,j,x,y,nx,ny,length,lij"
    assert len(rows) == 2 * t["n_facets"]
    assert set(np.unique(rows[:, 1][rows[:, 1] < 0])) <= {-1.0, -2.0}
    cells = meshio.read(out / "cells.vtu")
    assert sum(len(c.data) for c in cells.cells) == t["n_cells"]
    assert "aggregate_id" in cells.cell_data
    assert meshio.read(out / "facets.vtu").cells[0].type == "line"
    assert is_png(out / "tessellation.png")
