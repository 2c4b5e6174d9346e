"""ldpm study: families x seeds in parallel processes, resumable, with its outputs."""

import json

import numpy as np
import pytest

from ldpm_implicit.cli import main
from ldpm_implicit.io.plots import is_png

# the module's study is run once, on one worker (make test's --dist loadgroup)
pytestmark = pytest.mark.xdist_group("study")

FAMILY = """seed = 1
[specimen]
width = 30.0
height = 40.0
[aggregates]
d_min = 4.0
d_max = 8.0
fraction = 0.36
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    (d / "fam_a.toml").write_text(FAMILY)
    (d / "fam_b.toml").write_text(FAMILY + "[aggregates.elongation]\nmean = 2.0\n")
    (d / "s.toml").write_text('families = ["a", "b"]\nseeds = [1]\nprefix = "fam_"\n'
                              'processes = 2\n[overrides.loading]\nkind = "tension"\n'
                              'platens = "bonded"\n')
    assert main(["study", str(d / "s.toml"), "-o", str(d / "out")]) == 0
    return d


def test_study_outputs(study):
    out = study / "out"
    lines = (out / "study.csv").read_text().splitlines()
    assert lines[0].startswith("family,specimens,peak_stress_mean")
    assert [ln.split(",")[0] for ln in lines[1:]] == ["a", "b"]
    for name in ("mean_curves.png", "mesostructures.png", "failure_patterns.png"):
        assert is_png(out / name)
    s = json.loads((out / "b" / "seed_1" / "summary.json").read_text())
    assert "post-peak target" in s["stop_reason"]


def test_study_resumes_without_solving(study, capsys):
    out = study / "out"
    before = (out / "a" / "seed_1" / "summary.json").stat().st_mtime_ns
    assert main(["study", str(study / "s.toml"), "-o", str(out)]) == 0
    assert "0 specimens run, 2 already done" in capsys.readouterr().out
    assert (out / "a" / "seed_1" / "summary.json").stat().st_mtime_ns == before


def test_study_reruns_a_specimen_whose_case_changed(study, capsys):
    """Resuming must not keep results of other settings: a changed override reruns them."""
    out = study / "out2"
    s = (study / "s.toml").read_text().replace('families = ["a", "b"]', 'families = ["a"]')
    (study / "s2.toml").write_text(s)
    assert main(["study", str(study / "s2.toml"), "-o", str(out)]) == 0
    first = json.loads((out / "a" / "seed_1" / "summary.json").read_text())
    (study / "s2.toml").write_text(s + "[overrides.solver]\nstop_post_peak = 0.5\n")
    assert main(["study", str(study / "s2.toml"), "-o", str(out)]) == 0
    assert "1 specimens run, 0 already done" in capsys.readouterr().out
    again = json.loads((out / "a" / "seed_1" / "summary.json").read_text())
    assert "50%" in again["stop_reason"] and "20%" in first["stop_reason"]
    assert json.loads((out / "a" / "seed_1" / "summary.previous.json").read_text()) == first


def test_unknown_family_is_a_clear_error(study, capsys):
    bad = study / "bad.toml"
    bad.write_text('families = ["a", "zebra"]\nseeds = [1]\nprefix = "fam_"\n'
                   '[overrides.loading]\nkind = "tension"\n')
    assert main(["study", str(bad), "-o", str(study / "o2")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "zebra" in err and "families" in err


def test_missing_loading_section(study, capsys):
    bad = study / "bad2.toml"
    bad.write_text('families = ["a"]\nseeds = [1]\nprefix = "fam_"\n')
    assert main(["study", str(bad), "-o", str(study / "o3")]) == 2
    assert "[overrides.loading]" in capsys.readouterr().err


def test_paper_study_files_parse():
    from conftest import CASES, PAPER_FAMILIES

    from ldpm_implicit.studies import read_study

    full = read_study(CASES / "paper_compression.toml")
    quick = read_study(CASES / "paper_compression_quick.toml")
    assert full.families == quick.families == PAPER_FAMILIES
    assert full.seeds == (1, 2, 3, 4, 5) and quick.seeds == (1,)
    assert full.overrides["loading"]["kind"] == "compression"
    assert quick.overrides["solver"]["max_wall_time"] > 0
    # the held-out seeds run the study itself on other specimens
    held = read_study(CASES / "paper_compression_heldout.toml")
    assert held.families == full.families and held.overrides == full.overrides
    assert not set(held.seeds) & set(full.seeds) and len(held.seeds) == len(full.seeds)


def test_stiff_machine_curve_turns_snap_backs_into_drops():
    """Mean curves average the curve a displacement-controlled test would record: against
    the largest strain so far, strictly increasing, a snap-back as a drop."""
    from ldpm_implicit.io.study_outputs import stiff_machine_curve

    strain = np.array([0.0, 1.0, 2.0, 3.0, 2.5, 2.8, 3.5, 3.2, 4.0])
    stress = np.array([0.0, 10.0, 20.0, 25.0, 15.0, 16.0, 18.0, 12.0, 13.0])
    e, s = stiff_machine_curve(strain, stress)
    assert np.all(np.diff(e) > 0)
    assert e.tolist() == [0.0, 1.0, 2.0, 3.0, 3.5, 4.0]
    assert s.tolist() == [0.0, 10.0, 20.0, 16.0, 12.0, 13.0]
