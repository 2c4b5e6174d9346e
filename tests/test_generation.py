"""Generation and placement (paper section 3): grading, gamma draws, no overlap, seeds."""

import numpy as np
import pytest
import shapely
from conftest import CASES, PAPER_FAMILIES

from ldpm_implicit.cli import main
from ldpm_implicit.config import Distribution, parse_case
from ldpm_implicit.geometry import superellipse as se
from ldpm_implicit.geometry.grading import draw_shifted_gamma

# the six paper specimens generated once, on one worker (conftest.py)
pytestmark = pytest.mark.xdist_group("paper_families")


@pytest.mark.parametrize("family", PAPER_FAMILIES)
def test_paper_case_fraction_and_grading(paper_mesostructures, family):
    case, meso = paper_mesostructures[family]
    assert abs(meso.fraction - 0.36) < 0.005
    assert 400 < meso.n < 800
    sieves = np.asarray(case.aggregates.grading.sieves)
    largest_particle = np.pi * sieves[1:] ** 2 / 4
    assert np.all(np.abs(meso.interval_area() - meso.target_area) <= largest_particle)
    # Fuller (n = 0.5): the target shares follow P(D) = (D/D_max)^0.5
    passing = np.sqrt(sieves / sieves[-1])
    share = np.diff(passing) / (passing[-1] - passing[0])
    assert np.allclose(meso.target_area, 0.36 * 150 * 300 * share)
    # the particles' own sizes lie in their interval (area-equivalent circle diameter)
    d_eq = np.sqrt(4 * meso.areas / np.pi)
    assert np.all(d_eq >= sieves[meso.interval] - 1e-9)
    assert np.all(d_eq <= sieves[meso.interval + 1] + 1e-9)


@pytest.mark.parametrize("family", PAPER_FAMILIES)
def test_no_overlap_and_inside_by_shapely(paper_mesostructures, family):
    """Independent check: shapely polygons of finely sampled (unenlarged) particles."""
    _, meso = paper_mesostructures[family]
    pts = se.boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, 400)
    polys = shapely.polygons(pts)
    box = shapely.box(0, 0, meso.width, meso.height)
    assert np.all(shapely.contains(box, polys))
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys, predicate="intersects")
    assert np.all(i == j), f"{np.sum(i != j) // 2} overlapping pairs"


@pytest.mark.parametrize("mean,std", [(2.0, 0.5), (3.0, 1.0), (1.2, 0.05), (8.0, 2.0)])
def test_shifted_gamma_mean_and_std(mean, std):
    rng = np.random.default_rng(7)
    n = 200_000
    y = draw_shifted_gamma(rng, Distribution(mean, std), n)
    assert y.min() >= 1.0
    assert abs(y.mean() - mean) < 3 * std / np.sqrt(n)
    # standard error of the sample std, from the fourth moment
    se_std = np.sqrt(np.var((y - y.mean()) ** 2) / n) / (2 * std)
    assert abs(y.std() - std) < 3 * se_std


def test_zero_std_is_fixed():
    y = draw_shifted_gamma(np.random.default_rng(0), Distribution(2.5, 0.0), 10)
    assert np.all(y == 2.5)


def _small_case(tmp_path, seed, extra=""):
    path = tmp_path / f"c{seed}.toml"
    path.write_text(f"""seed = {seed}
[specimen]
width = 40.0
height = 40.0
[aggregates]
d_min = 4.0
d_max = 8.0
fraction = 0.3
{extra}
[aggregates.elongation]
mean = 2.0
std = 0.4
""")
    return path


def test_same_seed_same_particles_and_different_seed_differs(tmp_path):
    out = [tmp_path / name for name in ("a", "b", "c")]
    for o, seed in zip(out, (5, 5, 6)):
        assert main(["generate", str(_small_case(tmp_path, seed)), "-o", str(o), "-q"]) == 0
    text = [(o / "particles.csv").read_text() for o in out]
    assert text[0] == text[1]
    assert text[0] != text[2]
    assert text[0].splitlines()[0] == "id,x,y,a,b,m,angle"


def test_generate_outputs(tmp_path):
    import json

    import meshio

    from ldpm_implicit.io.plots import is_png

    assert main(["generate", str(_small_case(tmp_path, 1)), "-o", str(tmp_path / "o"),
                 "-q"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    for key in ("n_particles", "fraction_target", "fraction_actual", "intervals", "seed",
                "wall_time_s"):
        assert key in s
    data = np.loadtxt(tmp_path / "o" / "particles.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(data) == s["n_particles"]
    assert np.all(data[:, 3] <= data[:, 4])
    mesh = meshio.read(tmp_path / "o" / "mesostructure.vtu")
    assert len(mesh.cells[0].data) == s["n_particles"]
    assert is_png(tmp_path / "o" / "mesostructure.png")


def test_unreachable_fraction_is_a_clear_error(tmp_path, capsys):
    path = _small_case(tmp_path, 1).read_text().replace("fraction = 0.3", "fraction = 0.85")
    p = tmp_path / "dense.toml"
    p.write_text(path.replace("[aggregates]", "[aggregates]\nmax_tries = 300"))
    assert main(["generate", str(p), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "fraction reached" in err and "lower [aggregates] fraction" in err


def test_case_files_parse():
    from ldpm_implicit.config import read_case

    for fam in PAPER_FAMILIES:
        case = read_case(CASES / f"paper_{fam}.toml")
        assert case.specimen.height == 300.0 and case.aggregates.fraction == 0.36
    assert parse_case({"seed": 1, "specimen": {"width": 10.0, "height": 10.0},
                       "aggregates": {"d_min": 1.0, "d_max": 2.0, "fraction": 0.2}}
                      ).aggregates.boundary_points == 200
