"""The facet law kernel's shortcuts (law_kernel.py: a tension point under the least strength
without its boundary's transcendental functions, a compression point within sigma_s without
friction's exp, (30) without its powers at n_t = 1), paired within one run: every law
evaluation through model.evaluate (not account_path's compiled increments) is timed with
the shortcuts on or off in turn (their constants [20], [21] and [22] zeroed), which changes
no number and so not the path. The paper circles specimen at SCALE x its sides
(frictionless platens, lateral control): explicit dynamics to 0.9 x its peak after it,
IMPL-EX to 20 % post-peak.
Prints the median call with and without, and the summed time's ratio.
Run: .venv/bin/python benchmarks/bench_law_shortcuts.py [--scale 1] [--scheme implex]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from bench_schemes import specimen  # noqa: E402

import ldpm_implicit.mechanics.law_kernel as law_kernel  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import explicit_dynamics, implex  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--scheme", choices=("implex", "explicit_dynamics"), default="implex")
    a = ap.parse_args()
    case, lattice, base = specimen(scale=a.scale)
    problem = path_problem(case, lattice)
    inner = law_kernel.evaluate_points
    spent = {True: [], False: []}
    turn = [False]

    def timed(c, *rest):
        turn[0] = not turn[0]
        if not turn[0]:                       # every other call without the shortcuts
            c = c.copy()
            c[20] = c[21] = c[22] = 0.0
        t = time.perf_counter()
        inner(c, *rest)
        spent[turn[0]].append(time.perf_counter() - t)

    law_kernel.evaluate_points = timed        # (model.evaluate reads it at each call)
    explicit = a.scheme == "explicit_dynamics"
    settings = replace(base, stop_post_peak=0.9 if explicit else 0.2, max_steps=10**6,
                       max_lateral_strain=0.05)
    own = explicit_dynamics.Settings() if explicit else implex.Settings()
    res = follow_path(problem, settings, own)
    problem.destroy()
    on, off = np.array(spent[True]), np.array(spent[False])
    print(f"{a.scheme}, {a.scale:g} x the sides, {lattice.n_cells} cells, "
          f"{len(res.records)} records: {len(on) + len(off)} law calls; median "
          f"{1e3 * np.median(on):.3f} ms with the shortcuts, {1e3 * np.median(off):.3f} "
          f"without; summed time with / without (a call each) {on.mean() / off.mean():.3f}")


if __name__ == "__main__":
    main()
