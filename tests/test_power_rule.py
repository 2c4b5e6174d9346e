"""The power study's rule (cases/power_study.py) on samples whose answer is known: an interval
of the relative difference of two means that must exclude zero, one that must include it,
and the verdicts of each kind of finding."""

import sys

import numpy as np
import pytest
from conftest import CASES

sys.path.insert(0, str(CASES))
import power_study  # noqa: E402


def test_the_interval_excludes_zero_for_separated_families_and_includes_it_for_one():
    rng = np.random.default_rng(1)
    a, b = rng.normal(100.0, 10.0, 20), rng.normal(130.0, 10.0, 20)
    est, lo, hi = power_study.interval(a, b, 0.99)
    assert 0.2 < est < 0.4 and 0.0 < lo < est < hi
    c = rng.normal(100.0, 10.0, 20)
    _, lo, hi = power_study.interval(a, c, 0.95)
    assert lo < 0.0 < hi
    # a higher level gives a wider interval
    _, lo99, hi99 = power_study.interval(a, c, 0.99)
    assert lo99 < lo and hi99 > hi


@pytest.mark.parametrize("direction,lo,hi,expect", [
    ("higher", 0.05, 0.30, "holds"), ("higher", -0.30, -0.05, "does not hold"),
    ("higher", -0.05, 0.30, "undecided"), ("lower", -0.08, -0.01, "holds"),
    ("lower", 0.01, 0.08, "does not hold"), ("alike", -0.04, 0.09, "holds"),
    ("alike", 0.12, 0.30, "does not hold"), ("alike", 0.02, 0.15, "undecided"),
    ("higher", np.nan, np.nan, "undecided")])
def test_verdicts(direction, lo, hi, expect):
    assert power_study.verdict(direction, lo, hi) == expect


def test_a_finer_step_runs_section_names_its_step_and_leaves_the_docs_markers_out():
    """power_report.markdown of a --divide run: its title and command name the step control's
    divisor, and it carries no docs/results.md markers (a --divide run's section is its
    folder's, so that --docs never takes it for the default step's)."""
    import power_report

    rng = np.random.default_rng(2)
    families = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2",
                "rectangles_3")
    runs = {f: [{"seed": s, "peak_stress": 25.0 + rng.normal(),
                 **{k: 1.0 + rng.random() for k in power_study.CANDIDATES}}
                for s in range(1, 6)] for f in families}
    rows = power_study.comparisons(runs, 8)
    record = [{"round": 1, "ran": 30, "wall_s": 60.0}]
    default = power_report.markdown(runs, rows, record, {}, "abc1234")
    finer = power_report.markdown(runs, rows, record, {}, "abc1234", divide=4.0)
    assert default.startswith(power_report.BEGIN) and power_report.END in default
    assert power_report.BEGIN not in finer and power_report.END not in finer
    assert "(commit abc1234, IMPL-EX's step control / 4)" in finer
    assert "power_study.py out/power_K4 --divide 4`" in finer
    assert "step control" not in default.splitlines()[2]


def test_the_report_names_the_commits_the_rounds_ran_on():
    """power_report.run_commits: the rounds' own commits, each once in order (a study resumed
    on newer code names both; an invocation that ran nothing, neither), not the HEAD when the
    report is written."""
    import power_report

    record = [{"round": 1, "ran": 30, "commit": "aaa1111"},
              {"round": 2, "ran": 30, "commit": "aaa1111"},
              {"round": 3, "ran": 12, "commit": "bbb2222"}, {"round": "rounding", "ran": 60},
              {"round": 3, "ran": 0, "commit": "ccc3333"}]
    assert power_report.run_commits(record) == "aaa1111, bbb2222, unknown"
    assert power_report.run_commits([]) == "unknown"
