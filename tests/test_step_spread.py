"""cases/step_spread.py on what its answer is known for: the study file it writes divides the
step control and nothing else, a family mean the step moves by more than its 95 % half-width
is not decided on while one it leaves is, and the comparisons are the family means'."""

import sys

import numpy as np
from conftest import CASES

sys.path.insert(0, str(CASES))
import step_spread  # noqa: E402

from ldpm_implicit.solvers.implex_settings import Settings  # noqa: E402
from ldpm_implicit.studies import read_study  # noqa: E402
from ldpm_implicit.tomltable import load_toml  # noqa: E402


def test_the_study_file_divides_the_step_control_only(tmp_path):
    ix = Settings()
    base = load_toml(step_spread.STUDY)
    default = load_toml(step_spread.step_study_file(tmp_path, 1.0, [1, 2, 3]))
    divided_path = step_spread.step_study_file(tmp_path, 4.0, [1, 2, 3])
    divided = load_toml(divided_path)
    assert "implex" not in default["overrides"]["solver"]
    assert divided["overrides"]["solver"]["implex"] == {
        "target": ix.target / 4, "softening_target": ix.softening_target / 4,
        "max_growth": ix.max_growth / 4}
    # everything else is the power study's: its other overrides, families, the seeds asked
    rest = {k: v for k, v in divided["overrides"]["solver"].items() if k != "implex"}
    assert rest == base["overrides"]["solver"]
    spec = read_study(divided_path)
    assert list(spec.seeds) == [1, 2, 3] and list(spec.families) == base["families"]
    assert divided_path.parents[1] == tmp_path / "K4"


def _runs(means: dict, key: str, shift: float = 0.0, n: int = 10) -> dict:
    rng = np.random.default_rng(3)
    return {fam: [{"seed": s, key: m + shift + 5.0 * z, "peak_stress": 25.0 + 0.5 * z}
                  for s, z in enumerate(rng.standard_normal(n), 1)]
            for fam, m in means.items()}


def test_a_mean_moved_past_its_half_width_is_not_decided_on():
    key = step_spread.ENERGY
    means = {"circles": 400.0, "ellipses_2": 350.0}
    default = _runs(means, key)
    # the 95 % half-width of a mean of 10 values of sd 5 is ~3: a shift of 10 is past it
    moved = step_spread.mean_shifts(default, _runs(means, key, shift=10.0), list(means))
    kept = step_spread.mean_shifts(default, _runs(means, key, shift=0.5), list(means))
    assert moved[key]["stable"] is False and moved[key]["shift_over_half_width"] > 2
    assert kept[key]["stable"] is True and kept[key]["shift_over_half_width"] < 0.5
    assert kept["peak_stress"]["shift_over_half_width"] == 0.0      # the peaks not moved
    half = moved[key]["half_width_95"]
    assert 1.5 < half < 5.0


def test_the_comparisons_are_the_family_means():
    key = step_spread.ENERGY
    default = _runs({"circles": 400.0, "ellipses_2": 300.0}, key)
    divided = _runs({"circles": 400.0, "ellipses_2": 400.0}, key)
    rows = step_spread.differences(default, divided)
    row = next(r for r in rows if r["measure"] == key and r["second"] == "ellipses_2")
    mean = {name: {f: np.mean([r[key] for r in runs[f]]) for f in runs}
            for name, runs in (("default", default), ("divided", divided))}
    for name in ("default", "divided"):
        want = mean[name]["ellipses_2"] / mean[name]["circles"] - 1
        assert abs(row[name]["difference"] - want) < 1e-12
    lo, hi = row["default"]["interval_95"]
    assert hi < 0.0                       # -25 %, its interval clear of zero
    lo, hi = row["divided"]["interval_95"]
    assert lo < 0.0 < hi                  # equal means
    # the families absent from the runs give no number, not an error
    assert all(not np.isfinite(r["default"]["difference"]) for r in rows
               if "squares" in (r["first"], r["second"]))


def test_a_set_names_the_commits_its_specimens_ran_on(tmp_path, monkeypatch):
    # a resumed invocation that runs nothing adds no commit: the report names the runs' code
    ran = iter([2, 0, 1])
    shas = iter(["aaa1111", "bbb2222", "ccc3333"])
    sha = ["?"]

    def fake_study(path, out, progress=False):
        return type("R", (), {"ran": next(ran)})()

    def fake_commit():
        return sha[0]

    monkeypatch.setattr(step_spread, "study", fake_study)
    monkeypatch.setattr(step_spread, "specimens", lambda *a: {})
    monkeypatch.setattr(step_spread, "commit", fake_commit)
    records = []
    for _ in range(3):
        sha[0] = next(shas)
        records = step_spread.run_set(tmp_path, 4.0, [1, 2, 3])[2]
    assert [(r["ran"], r["commit"]) for r in records] == [(2, "aaa1111"), (1, "ccc3333")]
    assert step_spread.run_commits(records) == "aaa1111, ccc3333"
