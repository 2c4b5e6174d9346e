"""Shared fixtures: the paper's six cases are generated once per test session (a
session a worker under pytest-xdist: their tests share one, ``xdist_group("paper_families")``
with make test's ``--dist loadgroup``)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
PAPER_FAMILIES = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2",
                  "rectangles_3")


@pytest.fixture(scope="session")
def paper_mesostructures():
    from ldpm_implicit.config import read_case
    from ldpm_implicit.geometry import generate_mesostructure

    out = {}
    for fam in PAPER_FAMILIES:
        case = read_case(CASES / f"paper_{fam}.toml")
        out[fam] = (case, generate_mesostructure(case)[0])
    return out
