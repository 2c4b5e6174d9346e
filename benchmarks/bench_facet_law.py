"""Facet-law throughput: 10^6 point evaluations with the consistent tangent.

Run: .venv/bin/python benchmarks/bench_facet_law.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from facet_helpers import random_states  # noqa: E402

from ldpm_implicit.mechanics.facet_law import facet_response  # noqa: E402
from ldpm_implicit.mechanics.params import FacetParams  # noqa: E402


def main(n: int = 10**6, repeats: int = 5) -> None:
    p = FacetParams()
    c, state, (eN, eT, eV), _ = random_states(p, n, steps=2)
    E = (eN * 1.1, eT * 1.1, eV * 1.1)
    for tangent in ("none", "secant", "consistent"):
        best = min(_time(p, c, E, state, tangent) for _ in range(repeats))
        print(f"| {n:,} points, tangent = {tangent} | {best:.3f} s |")


def _time(p, c, E, state, tangent):
    t0 = time.perf_counter()
    facet_response(p, c, *E, state, tangent=tangent)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
