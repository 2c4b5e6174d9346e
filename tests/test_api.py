"""The public API (issue 15): a script that uses only the documented names matches `ldpm
run` exactly; the example scripts under cases/ run in their quick form, each checked by one
number; progress is shown, bounded, and quiet on request."""

import importlib.util
import json

import numpy as np
import pytest
from conftest import CASES

import ldpm_implicit
from ldpm_implicit import Case, CaseError, run
from ldpm_implicit.cli import main
from ldpm_implicit.io.curves import read_curve

OVERRIDES = {"specimen.width": 30.0, "specimen.height": 40.0, "aggregates.d_max": 8.0,
             "loading.kind": "tension", "loading.platens": "bonded",
             "solver.control": "dissipation"}


def test_the_api_script_matches_ldpm_run_exactly(tmp_path):
    case = Case.load(CASES / "paper_circles.toml", OVERRIDES)
    res = run(case)
    stress = res.curve["axial_stress"]
    assert res.summary["peak_stress"] == pytest.approx(stress.max(), rel=1e-7)
    assert res.summary["status"] == "finished" and res.exit_code == 0
    sets = [f"--set={k}={json.dumps(v)}" for k, v in OVERRIDES.items()]
    assert main(["run", str(CASES / "paper_circles.toml"), "-o", str(tmp_path / "cli"), "-q",
                 *sets]) == 0
    cli = tmp_path / "cli"
    assert (cli / "curve.csv").read_bytes() == (res.directory / "curve.csv").read_bytes()
    s = json.loads((cli / "summary.json").read_text())
    assert s["peak_stress"] == res.summary["peak_stress"]
    np.testing.assert_array_equal(read_curve(cli / "curve.csv")["axial_stress"], stress)
    saved = res.save(tmp_path / "saved")
    assert sorted(p.name for p in saved.iterdir()) == sorted(p.name for p in cli.iterdir())


def test_overrides_are_checked_as_the_file_is():
    with pytest.raises(CaseError, match=r"\[specimen\] widht: unknown key"):
        Case.load(CASES / "paper_circles.toml", {"specimen.widht": 40.0})
    with pytest.raises(CaseError, match=r"\[specimen\] width = -1.0: must be in"):
        Case.from_dict({"seed": 1, "specimen": {"width": 1.0, "height": 2.0},
                        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.3}},
                       {"specimen.width": -1.0})
    with pytest.raises(CaseError, match="is a value, not a table"):
        Case.load(CASES / "paper_circles.toml", {"seed.x": 1})
    case = Case.load(CASES / "paper_circles.toml", {"specimen.width": 40.0})
    assert case.specimen.width == 40.0 and case.inputs_hash() != Case.load(
        CASES / "paper_circles.toml").inputs_hash()


def test_public_names_are_typed():
    import inspect
    from pathlib import Path

    assert (Path(ldpm_implicit.__file__).parent / "py.typed").exists()
    for name in ldpm_implicit.__all__:
        obj = getattr(ldpm_implicit, name)
        if inspect.isfunction(obj):
            hints = obj.__annotations__
            assert "return" in hints and all(p in hints for p in inspect.signature(obj).parameters)


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, CASES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_example_size_effect(tmp_path):
    """Notched beams: the nominal strength falls with the depth, no faster than LEFM's
    -1/2, and the size-effect law's transitional size D0 is positive (quick: one seed)."""
    fit = _example("size_effect").main(tmp_path, quick=True)
    assert -0.5 < fit["slope"] < 0.0
    assert 0 < fit["D0"] < float("inf")
    assert all(r[-1] for r in fit["rows"])      # every beam complete


def test_example_platen_effect(tmp_path):
    """Friction at the platens makes the short specimen (h/d = 1) stronger than the slender
    one, the more the more it restrains: measured peak ratios 0.96 (frictionless), 1.15
    (mu = 0.1) and 1.75 (bonded) on the quick specimens."""
    ratios = _example("platen_effect").main(tmp_path, quick=True)["ratios"]
    assert 0.85 < ratios["frictionless"] < 1.1
    assert ratios["frictionless"] < ratios["friction mu=0.1"] < ratios["bonded"]


def test_example_spacing_convergence(tmp_path):
    """The tessellation converges at about first order in the grid spacing."""
    order = _example("spacing_convergence").main(tmp_path, quick=True)
    assert 0.7 < order < 1.6


def test_example_strength_sweep(tmp_path):
    """The specimen's tensile strength grows monotonically with the facets' sigma_t."""
    growth = _example("strength_sweep").main(tmp_path, quick=True)
    assert growth > 1.0
    rows = (tmp_path / "strength_sweep.csv").read_text().splitlines()[1:]
    ft = [float(r.split(",")[1]) for r in rows]
    assert all(b > a for a, b in zip(ft, ft[1:]))


def test_progress_lines_in_a_log_and_quiet(tmp_path, capsys):
    case = tmp_path / "c.toml"
    from ldpm_implicit.studies import dump_toml

    data = Case.load(CASES / "paper_circles.toml", OVERRIDES).data
    case.write_text(dump_toml(data) + "\n")
    assert main(["run", str(case), "-o", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.splitlines()
    # not a terminal: plain lines, at most one per 10 s (this run takes a few seconds)
    assert 1 <= len(err) <= 2 and "stress" in err[0] and "\r" not in err[0]
    assert main(["run", str(case), "-o", str(tmp_path / "b"), "-q"]) == 0
    assert capsys.readouterr().err == ""
