"""ldpm run with the LDPM law: a small tension specimen to 20 % post-peak, end to end."""

import json

import numpy as np
import pytest
from support import run_text

from ldpm_implicit.cli import main
from ldpm_implicit.io.curves import read_curve
from ldpm_implicit.io.plots import is_png

CASE = """seed = 3
[specimen]
width = 30.0
height = 40.0
[aggregates]
d_min = 4.0
d_max = 8.0
fraction = 0.36
[loading]
kind = "tension"
platens = "bonded"
"""


def _run_case(tmp_path_factory, text: str):
    """A case file with ``text`` run through the API; returns its output directory."""
    res = run_text(text, tmp_path_factory.mktemp("run"))
    assert res.exit_code == 0
    return res.directory


@pytest.fixture(scope="module")
def tension_run(tmp_path_factory):
    return _run_case(tmp_path_factory, CASE)


def test_tension_curve_rises_peaks_and_falls(tension_run):
    s = json.loads((tension_run / "summary.json").read_text())
    assert "post-peak target" in s["stop_reason"]
    c = read_curve(tension_run / "curve.csv")
    stress = c["axial_stress"]
    k = int(np.argmax(stress))
    assert 0 < k < len(stress) - 1
    assert stress[-1] <= 0.2 * stress[k]
    # the tensile strength of Table 1's facets gives a macroscopic strength near sigma_t
    assert 2.0 < s["peak_stress"] < 3.7
    for key in ("peak_stress", "strain_at_peak", "E_apparent", "energy_to_20pct_post_peak",
                "n_particles", "n_facets", "n_dofs", "steps", "iterations", "wall_time_s",
                "stop_reason"):
        assert key in s
    assert is_png(tension_run / "curve.png")
    # the elastic first step: near the lattice's apparent modulus (docs/theory.md)
    assert 18000 < s["E_apparent"] < 26000
    assert c["axial_strain"][0] == 0 and c["axial_stress"][0] == 0      # starts unloaded


def test_tension_energy_columns_balance(tension_run):
    c = read_curve(tension_run / "curve.csv")
    # external work = stored + dissipated: dissipation never exceeds the work done, and by
    # the end (crack open, specimen unloaded) most of the work is dissipated
    assert np.all(c["dissipated_energy"] <= c["external_work"] * (1 + 1e-6) + 1e-12)
    assert c["dissipated_energy"][-1] > 0.5 * c["external_work"][-1]
    # Newton steps end in balance: the full law's residual within the loose tolerance
    # (1e-3 of the peak force) at every step, and the summary reports the largest
    s = json.loads((tension_run / "summary.json").read_text())
    assert np.all(c["out_of_balance"] <= 1e-3) and s["max_out_of_balance"] <= 1e-3
    assert s["complete"] and s["peak_passed"] and s["jump_steps"] == 0


COMPRESSION = CASE.replace("height = 40.0", "height = 60.0") \
    .replace('"tension"', '"compression"').replace('"bonded"', '"frictionless"') + """[solver]
control = "indirect"
stop_post_peak = 0.5
[solver.newton]
softening = "explicit"
relaxation_steps = 300
"""


@pytest.fixture(scope="module")
def compression_run(tmp_path_factory):
    return _run_case(tmp_path_factory, COMPRESSION)


def test_compression_to_post_peak_end_to_end(compression_run):
    """30 x 60 mm between frictionless platens, lateral-expansion control with explicit
    softening: through the peak (the splitting snap-back, followed by the lateral gauge) to
    half the peak stress; outputs as for tension."""
    import meshio

    s = json.loads((compression_run / "summary.json").read_text())
    assert "post-peak target" in s["stop_reason"], s["stop_reason"]
    c = read_curve(compression_run / "curve.csv")
    stress = c["axial_stress"]
    k = int(np.argmax(stress))
    assert 0 < k < len(stress) - 1 and stress[-1] <= 0.5 * stress[k]
    # rises to the peak; a local splitting event at ~0.75 x peak drops it by 1.5-2.2 % of
    # the peak in one step with every solver variant (explicit tolerance 1-0.25 %, held or
    # extrapolated history: 0.41-0.60 MPa)
    assert np.all(np.diff(stress[:k + 1]) > -0.03 * stress[k])
    # compression: strength ~ 7 x the tensile one (target concrete: 25.9 / 3.0)
    assert 15.0 < s["peak_stress"] < 40.0
    assert c["lateral_strain"][-1] > c["lateral_strain"][k] > 0     # it expands laterally
    # the dissipated (and damped) energy never exceeds the work done
    assert np.all(c["dissipated_energy"] + c["viscous_work"]
                  <= c["external_work"] * (1 + 1e-6) + 1e-12)
    for name in ("curve.png", "cracks.png"):
        assert is_png(compression_run / name)
    pvd = (compression_run / "facets.pvd").read_text()
    last = [line.split('file="')[1].split('"')[0] for line in pvd.splitlines()
            if "file=" in line][-1]
    mesh = meshio.read(compression_run / last)
    for field in ("crack_opening", "damage", "sigma_N", "sigma_T", "slip"):
        assert field in mesh.cell_data
    # facets slid under friction (measured 0.045 mm at the end of this run)
    assert np.abs(mesh.cell_data["slip"][0]).max() > 0.01


@pytest.mark.parametrize("text,field", [
    ("[loading]\nkind = \"shear\"\n", "[loading] kind"),
    ("[loading]\nkind = \"tension\"\ndisplacement = -1.0\n", "[loading] displacement"),
    ("[solver]\ncontrol = \"magic\"\n", "[solver] control"),
    ("[solver]\nstop_post_peak = 1.5\n", "[solver] stop_post_peak"),
    ("[output]\nfigures = 1\n", "[output] figures"),
    ("[output]\nvtu = false\n", "[output] vtu"),
])
def test_bad_run_sections(tmp_path, capsys, text, field):
    base = CASE.split("[loading]")[0]
    extra = "" if "[loading]" in text else "[loading]\nkind = \"tension\"\n"
    path = tmp_path / "bad.toml"
    path.write_text(base + text + extra)
    assert main(["run", str(path), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err


def test_time_series_and_crack_map(tension_run):
    import meshio

    assert is_png(tension_run / "cracks.png")
    pvd = (tension_run / "facets.pvd").read_text()
    files = [line.split('file="')[1].split('"')[0] for line in pvd.splitlines()
             if "file=" in line]
    assert len(files) >= 3
    last = meshio.read(tension_run / files[-1])
    for field in ("crack_opening", "damage", "sigma_N", "sigma_T", "slip"):
        assert field in last.cell_data
    cells = meshio.read(tension_run / files[-1].replace("_facets", "_cells"))
    assert {"u", "v", "theta"} <= set(cells.cell_data)
    # the tensile crack crosses the specimen: open facets from one side to the other
    w = last.cell_data["crack_opening"][0]
    pts = last.points[last.cells[0].data].mean(axis=1)
    open_x = pts[w > 0.1 * w.max(), 0]
    assert open_x.min() < 0.15 * 30.0 and open_x.max() > 0.85 * 30.0


def test_a_run_without_figures_or_fields_has_the_same_numbers(tension_run, tmp_path):
    """[output] figures = fields = false: no PNG, no ParaView file, the same curve.csv to
    the byte and the same measures; its own inputs hash (the files a run writes), the
    default's left as it was."""
    from ldpm_implicit import Case, run
    from ldpm_implicit.errors import CaseError

    res = run_text(CASE + "[output]\nfigures = false\nfields = false\n", tmp_path)
    assert res.exit_code == 0
    out = res.directory
    assert (out / "curve.csv").read_bytes() == (tension_run / "curve.csv").read_bytes()
    s, ref = (json.loads((d / "summary.json").read_text()) for d in (out, tension_run))
    for key in ("peak_stress", "energy_residual", "steps", "energy_to_20pct_post_peak"):
        assert s[key] == ref[key]
    written = {p.name for p in out.iterdir()}
    assert not {n for n in written if n.endswith((".png", ".vtu", ".pvd"))}
    assert "series" not in written and {"cracks.npz", "particles.csv"} <= written
    assert s["inputs"]["run"] != ref["inputs"]["run"]
    assert s["inputs"]["lattice"] == ref["inputs"]["lattice"]
    (tmp_path / "d.toml").write_text(CASE + "[output]\nfigures = true\n")
    assert Case.load(tmp_path / "d.toml").inputs_hash() == ref["inputs"]["run"]
    # resumed with every file asked for: refused, naming the [output] the run had
    with pytest.raises(CaseError, match=r"its run had \[output\] figures = false, fields = "
                                        r"false: the files a run writes are among its inputs"):
        run(Case.load(tmp_path / "d.toml"), out, resume=True)


def test_snapshots_follow_the_path_not_the_steps():
    """The ParaView frames: the first step, then one wherever the stress moved by 5 % of the
    peak or a strain by 5 % of its value. A path of 20 000 short steps (a ramp to the peak,
    then a saw-tooth of +-1 % of it while the lateral strain grows 1e-3 -> 4e-2) gets the
    frames the path asks for, not one per step or per tooth: measured 160 (414 at 2 %)."""
    from types import SimpleNamespace

    from ldpm_implicit.io.run_outputs import snapshot_due

    lattice = SimpleNamespace(width=150.0, height=300.0)
    snap: dict = {}
    n, frames = 20000, 0
    for k in range(n):
        ramp = min(k / 1000, 1.0)
        tooth = 0.01 * (-1) ** k if k > 1000 else 0.0
        stress = 25.0 * (ramp - 0.4 * max(k - 1000, 0) / n + tooth)
        lateral = 1e-3 + 4e-2 * max(k - 1000, 0) / n
        rec = SimpleNamespace(force=stress * lattice.width,
                              displacement=1.3e-3 * (k + 1) / 1000 * lattice.height,
                              gauge=lateral * lattice.width)
        frames += snapshot_due(rec, snap, lattice)
    assert 100 <= frames <= 250
    assert snapshot_due(SimpleNamespace(force=0.0, displacement=0.0, gauge=0.0), {}, lattice)
