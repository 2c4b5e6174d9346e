"""``ldpm calibrate``: three small scenes' targets met to 3 %, the written material.toml
reproducing them in a case file that takes it, and one-line errors for a wrong file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from ldpm_implicit import Case, run
from ldpm_implicit.calibration import calibrate, read_calibration
from ldpm_implicit.cli import main
from ldpm_implicit.errors import CaseError

EXAMPLE = Path(__file__).resolve().parents[1] / "cases" / "calibration"


def test_calibrate_meets_three_targets_and_its_material_reproduces_them(tmp_path):
    """The example's targets are 8 % above, 40 % above and 8 % below what Table 1's facets
    give on its scenes; the fit meets each to 3 % and the tension scene, run again with
    ``[material] file = material.toml``, gives the calibrated value to the last digits."""
    src = tmp_path / "cal"
    shutil.copytree(EXAMPLE, src)
    assert main(["calibrate", str(src / "calibrate.toml"), "-o", str(tmp_path / "o"),
                 "-q"]) == 0
    rep = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert rep["met"] and set(rep["targets"]) == {"tensile_strength", "fracture_energy",
                                                   "compressive_strength"}
    for t in rep["targets"].values():
        assert abs(t["achieved"] / t["target"] - 1) <= 0.03
    assert rep["runs_total"] >= 3 * rep["rounds"]     # (and a rerun under CMOD if one jumped)
    assert {r["control"] for r in rep["runs"]} <= {"dissipation_secant", "cmod",
                                                   "dissipation", "displacement", "indirect"}
    # the beam's stuck tails are given up (the example's stall_iterations = 20: 15 402
    # factorizations over the runs instead of 19 528 with it off, the same fit), and each
    # run's count is PETSc's to the few solves outside a scheme's steps (the full-Newton
    # iterations of a step retried with secants were once left out: 3143 against 3883 on
    # round 3's beam)
    runs = [json.loads(f.read_text()) for f in (tmp_path / "o" / "runs").glob("*/summary.json")]
    # the fit's runs write their numbers, not figures or ParaView files (FIT_OUTPUT)
    assert not list((tmp_path / "o" / "runs").glob("*/*.png"))
    assert not list((tmp_path / "o" / "runs").glob("*/*.vtu"))
    assert any("stalled 20 after its least" in m for s in runs for m in s["failures"])
    for s in runs:
        assert abs(s["lu_factorizations"] - s["factorizations"]) <= 0.02 * s["lu_factorizations"]
    (src / "tension.toml").write_text((src / "tension.toml").read_text()
                                      + '\n[material]\nfile = "../o/material.toml"\n')
    s = run(Case.load(src / "tension.toml"), tmp_path / "again").summary
    achieved = rep["targets"]["tensile_strength"]["achieved"]
    assert s["peak_stress"] == pytest.approx(achieved, rel=1e-9)


def _file(tmp_path, text: str) -> Path:
    for name in ("tension", "beam", "compression"):
        shutil.copy(EXAMPLE / f"{name}.toml", tmp_path / f"{name}.toml")
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, message", [
    ('[targets]\nstrength = 3.0\n[scenes]\nstrength = "tension.toml"\n', "unknown target"),
    ('[targets]\ntensile_strength = 3.0\n[scenes]\ntensile_strength = "beam.toml"\n',
     "is measured by kind = 'tension'"),
    ('[targets]\ntensile_strength = 3.0\nnominal_strength = 3.0\n[scenes]\n'
     'tensile_strength = "tension.toml"\nnominal_strength = "beam.toml"\n',
     "already sets sigma_t"),
    ('[targets]\ntensile_strength = -1.0\n[scenes]\ntensile_strength = "tension.toml"\n',
     r"\[targets\] tensile_strength = -1.0: must be in"),
    ('[targets]\ntensile_strength = 3.0\n[scenes]\n', r"\[scenes\] tensile_strength: "
     "required"),
    ('[targets]\ntensile_strength = 3.0\n[scenes]\ntensile_strength = "none.toml"\n',
     "not found"),
])
def test_a_wrong_calibration_file_is_one_line(tmp_path, text, message):
    with pytest.raises(CaseError, match=message):
        read_calibration(_file(tmp_path, text))


def test_a_target_out_of_reach_names_the_bound(tmp_path):
    """A compressive strength no r_st gives within the rounds allowed: the error says which
    target missed by how much, and the runs are kept."""
    p = _file(tmp_path, '[targets]\ncompressive_strength = 500.0\n[scenes]\n'
              'compressive_strength = "compression.toml"\n[calibrate]\nmax_rounds = 1\n')
    with pytest.raises(CaseError, match=r"compressive_strength .* against 500 .*max_rounds"):
        calibrate(p, tmp_path / "o", progress=False)
    assert (tmp_path / "o" / "calibration.json").exists()


def test_a_case_takes_a_material_file(tmp_path):
    (tmp_path / "m.toml").write_text("[material]\nsigma_t = 4.5\nl_t = 80.0\n")
    case = EXAMPLE / "tension.toml"
    text = case.read_text() + '\n[material]\nfile = "m.toml"\nl_t = 60.0\n'
    (tmp_path / "t.toml").write_text(text)
    p = Case.load(tmp_path / "t.toml").material.params
    assert (p.sigma_t, p.l_t) == (4.5, 60.0)      # the keys beside ``file`` win
    (tmp_path / "bad.toml").write_text("sigma_t = 4.5\n")
    (tmp_path / "t2.toml").write_text(case.read_text() + '\n[material]\nfile = "bad.toml"\n')
    with pytest.raises(CaseError, match="one \\[material\\] table"):
        Case.load(tmp_path / "t2.toml")


def test_a_fit_runs_a_jumped_beam_under_cmod_then_the_exact_dissipation(tmp_path, monkeypatch):
    """traced_run's chain: a run that jumped over its softening, then failed under CMOD, is
    run under the exact dissipation where a fit asks for it (calibrate's fallbacks), and
    returned as the CMOD run otherwise; each in its own folder."""
    from types import SimpleNamespace

    from ldpm_implicit import api, calibration

    outcomes = {"beam": {"complete": True, "work_of_fracture_traced": False},
                "beam_cmod": {"complete": False, "work_of_fracture_traced": True},
                "beam_cmod_dissipation": {"complete": True, "work_of_fracture_traced": True}}
    seen = []

    def fake_run(case, folder, resume=False, overwrite=False):
        seen.append((folder.name, case))
        return SimpleNamespace(summary=dict(outcomes[folder.name], control=case))

    monkeypatch.setattr(api, "run", fake_run)
    control_of = lambda extra: extra.get("solver.control", "scene")  # noqa: E731
    s, folder = calibration.traced_run(control_of, tmp_path / "beam",
                                       fallbacks=calibration.CALIBRATE_FALLBACKS)
    assert (folder.name, s["control"]) == ("beam_cmod_dissipation", "dissipation")
    assert seen == [("beam", "scene"), ("beam_cmod", "cmod"),
                    ("beam_cmod_dissipation", "dissipation")]
    seen.clear()
    s, folder = calibration.traced_run(control_of, tmp_path / "beam")
    assert (folder.name, s["complete"]) == ("beam_cmod", False) and len(seen) == 2


def test_a_failed_run_of_the_same_inputs_is_reused_not_retried(tmp_path, monkeypatch):
    """run_or_reuse with resume: a failed run whose inputs are the case's is its result (the
    docs scripts' tables do not change on a rerun); another case's failed run, or a resume
    not asked for, runs."""
    from types import SimpleNamespace

    from ldpm_implicit import api, calibration

    case = Case.load(EXAMPLE / "tension.toml")
    calls = []
    monkeypatch.setattr(api, "run", lambda c, folder, resume=False, overwrite=False: (
        calls.append((folder.name, resume)) or SimpleNamespace(summary={"status": "ran"})))
    folder = tmp_path / "t"
    folder.mkdir()
    failed = {"status": "failed", "stop_reason": "step 9: failed",
              "inputs": {"run": case.inputs_hash("run")}}
    (folder / "summary.json").write_text(json.dumps(failed))
    assert calibration.run_or_reuse(case, folder) == failed and calls == []
    assert calibration.run_or_reuse(case, folder, resume=False)["status"] == "ran"
    other = Case.load(EXAMPLE / "tension.toml", {"material.sigma_t": 3.0})
    assert calibration.run_or_reuse(other, folder)["status"] == "ran"
    assert calls == [("t", False), ("t", True)]
