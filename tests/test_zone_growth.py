"""A zone of particles that grows during the loading ([model] grow; continuum/grow.py,
zone_growth.py): the state's transfer exact where it can be, a growing beam's peak that of
the full lattice, a resumed growing run the uninterrupted one, and the inputs it refuses."""

import json
import signal
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from support import kill_when

from ldpm_implicit import api
from ldpm_implicit.config import Case
from ldpm_implicit.continuum.grow import cell_map, point_map, specimen_xy, transfer_q
from ldpm_implicit.continuum.zone import on_grid, strip_lattice, zone_lattice
from ldpm_implicit.errors import CaseError
from ldpm_implicit.geometry import generate_mesostructure

AGG_BEAM = {"d_min": 4.0, "d_max": 10.0, "fraction": 0.36, "grading": "fuller",
            "enlargement": {"absolute": 1.0}}
# the D = 93 mm beam with the validation's calibrated facets; the first zone the smallest
# (initial_threshold 1.0: 27 % of the beam), grown where the continuum reaches 0.4 sigma_t
BEAM = {"specimen": {"width": 223.2, "height": 93.0}, "aggregates": AGG_BEAM,
        "material": {"sigma_t": 4.34, "l_t": 263.9},
        "loading": {"kind": "three_point_bending", "span": 202.368, "bearing_width": 9.3},
        "notch": {"depth": 27.9}}
GROWING = {"adaptive": True, "threshold": 0.4, "initial_threshold": 1.0}
LDPM = [sys.executable, "-m", "ldpm_implicit.cli"]


@pytest.fixture(scope="module")
def two_zones():
    """A first zone and one 25 mm wider on each side, of the same beam's aggregates."""
    case = Case.from_dict({**BEAM, "seed": 1, "model": GROWING})
    whole, _ = generate_mesostructure(case)
    old, _, zone, _ = zone_lattice(case, whole)
    wide = on_grid(replace(zone, x0=zone.x0 - 25.0, x1=zone.x1 + 25.0), case.spacing())
    new, _, _ = strip_lattice(case, wide, whole, old.continuum.constants)
    return old, new


def test_a_rigid_motion_moves_onto_the_grown_zone_exactly(two_zones):
    """The old cells keep their q to the bit; a new cell takes the continuum's field, which
    for a rigid motion of the old model is that motion, with its rotation: to rounding."""
    old, new = two_zones
    a, b, theta = 0.01, -0.02, 1e-3
    xy = specimen_xy(old)
    q = np.zeros(3 * (old.n_cells + 2))
    q[0:3 * old.n_cells:3] = a - theta * xy[:, 1]
    q[1:3 * old.n_cells:3] = b + theta * xy[:, 0]
    q[2:3 * old.n_cells:3] = theta
    cells = cell_map(old, new)
    moved = transfer_q(old, new, cells, q)
    kept = cells >= 0
    particles = old.n_cells - len(old.continuum.bodies)
    assert np.sum(kept & (cells < particles)) == particles and (~kept).sum() > 20
    k = np.flatnonzero(kept)
    for c in range(3):
        assert np.array_equal(moved[3 * k + c], q[3 * cells[k] + c])
    fresh = np.setdiff1d(np.flatnonzero(~kept), new.continuum.bodies)
    xn = specimen_xy(new)[fresh]
    assert np.allclose(moved[3 * fresh], a - theta * xn[:, 1], rtol=0, atol=1e-12)
    assert np.allclose(moved[3 * fresh + 1], b + theta * xn[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(moved[3 * fresh + 2], theta, rtol=0, atol=1e-12)


def test_the_facets_inside_the_old_zone_keep_their_points(two_zones):
    """Every old point whose two cells are kept and whose facet was not trimmed at the old
    continuum's edge is the same point in the new lattice (measured: all of them; the
    trimmed ones matched but moved, those trimmed to no length new); a point of a new cell
    is new."""
    old, new = two_zones
    cells = cell_map(old, new)
    match, same = point_map(old, new, cells)
    fc = new.point_cells
    both_old = (cells[fc[:, 0]] >= 0) & ((fc[:, 1] < 0) | (cells[np.maximum(fc[:, 1], 0)] >= 0))
    assert np.all(match[~both_old] == -1)
    # an old point the trim cut to no length carried no force: its history is not taken
    assert np.all(old.point_length[match[match >= 0]] > 0)
    assert np.any(old.point_length == 0)
    cells_pts = ~np.isin(old.point_cells[:, 0], old.continuum.bodies)
    n_old = int(cells_pts.sum())
    assert same.sum() >= 0.8 * n_old
    # a point kept whole has the old point's place
    off = np.array([new.continuum.offset - old.continuum.offset, 0.0])
    assert np.allclose(new.point_xy[same] + off, old.point_xy[match[same]], atol=1e-9)


def test_a_growing_beam_has_the_full_lattices_peak():
    """The D = 93 mm beam (seed 1) from its smallest zone: the zone grows during the run
    (measured: once, at step 15, from 27 % to 45 % of the beam), the step is redone, and
    the peak is the full lattice's within 3 % (measured +0.2 %; seeds 2, 3: +0.8, +0.5 %),
    in balance, the energy closed to 0.2 % across the growth (measured -0.06 %)."""
    full = api.run(Case.from_dict({**BEAM, "seed": 1})).summary
    grown = api.run(Case.from_dict({**BEAM, "seed": 1, "model": GROWING})).summary
    assert full["status"] == grown["status"] == "finished"
    zone = grown["zone"]
    assert zone["grew"] >= 1 and zone["final_share_of_specimen"] > zone["share_of_specimen"]
    assert all(g["rebalanced"] for g in zone["growth"])
    assert zone["final_n_cells"] < 0.6 * full["tessellation"]["n_cells"]
    assert grown["peak_load"] == pytest.approx(full["peak_load"], rel=0.03)
    assert abs(grown["energy_residual"]) < 2e-3
    assert grown["max_out_of_balance"] < 1e-3


# BEAM and GROWING of seed 2 as a case file
GROWING_TOML = """seed = 2
[specimen]
width = 223.2
height = 93.0
[aggregates]
d_min = 4.0
d_max = 10.0
fraction = 0.36
grading = "fuller"
[aggregates.enlargement]
absolute = 1.0
[material]
sigma_t = 4.34
l_t = 263.9
[loading]
kind = "three_point_bending"
span = 202.368
bearing_width = 9.3
[notch]
depth = 27.9
[model]
adaptive = true
threshold = 0.4
initial_threshold = 1.0
"""


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("growing")
    case = folder / "case.toml"
    case.write_text(GROWING_TOML)
    # each run in a process of its own, as the killed one: a pytest worker that ran other
    # tests first gave a noise-level entry (a dissipation of 1e-11 N mm) another last digit
    subprocess.run(LDPM + ["run", str(case), "-o", str(folder / "a"), "-q"], check=True)
    return case, folder / "a"


@pytest.mark.xdist_group("growing")   # the uninterrupted run made once, on one worker
@pytest.mark.parametrize("rows", [10, 30], ids=["before-growth", "after-growth"])
def test_a_growing_run_killed_and_resumed_is_the_uninterrupted_one(tmp_path, uninterrupted,
                                                                   rows):
    """kill -9 before the zone grew (step 15) and after it, then --resume: the same curve
    byte for byte (a resumed run rebuilds the last zone from its checkpoint)."""
    case, a = uninterrupted
    b = tmp_path / "b"
    code = kill_when(LDPM + ["run", str(case), "-o", str(b), "-q", "--checkpoint-every", "7"],
                     b / "curve.csv", rows, signal.SIGKILL)
    assert code == -signal.SIGKILL
    subprocess.run(LDPM + ["run", str(case), "-o", str(b), "-q", "--resume"], check=True)
    assert (b / "curve.csv").read_bytes() == (a / "curve.csv").read_bytes()
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sb["resumed_from_step"] > 0 and sa["zone"]["grew"] == sb["zone"]["grew"] >= 1


@pytest.mark.parametrize("extra, message", [
    ({"model": {**GROWING, "zone_aggregates": "own"}},
     '[model] grow = true: needs zone_aggregates = "whole"'),
    ({"model": GROWING, "solver": {"scheme": "implex", "control": "cmod"}},
     '[model] grow = true: the zone grows under [solver] scheme = "newton" only'),
])
def test_growth_refuses_what_it_cannot_do(extra, message):
    with pytest.raises(CaseError) as err:
        Case.from_dict({**BEAM, "seed": 1, **extra})
    assert message in str(err.value)
