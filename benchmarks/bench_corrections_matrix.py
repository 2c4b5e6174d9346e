"""IMPL-EX's corrections on the iterate's matrix (refactored each iteration, the default)
against the step's own factorization kept (``corrections_matrix = "step"``, 3, 6 and 10
iterations; ``"anderson"``, its iterations mixed, 6 and 10): the six paper families (seed 1,
frictionless, lateral control) to 20 % post-peak, one process, each family's variants one
after the other. Prints one JSON line a run: steps, matrices (factorizations), per step,
wall (s), peak (MPa), max out-of-balance, energy residual, complete, then each variant's
sums.
Run: .venv/bin/python benchmarks/bench_corrections_matrix.py [variant,...] [--scale S]
[--families a,b] [--cap SECONDS] (--scale: the specimen's sides x S, 150 x 300 mm at 1)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_schemes import specimen  # noqa: E402

from ldpm_implicit.io.curves import curve_rows, curve_summary  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402

VARIANTS = {"iterate3": {}, "step3": {"corrections_matrix": "step"},
            "step6": {"corrections_matrix": "step", "corrections": 6},
            "step10": {"corrections_matrix": "step", "corrections": 10},
            "anderson6": {"corrections_matrix": "anderson", "corrections": 6},
            "anderson10": {"corrections_matrix": "anderson", "corrections": 10}}
FAMILIES = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2", "rectangles_3")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("variants", nargs="?", default=",".join(VARIANTS))
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--cap", type=float, default=None, help="a run's wall-time safety stop")
    args = ap.parse_args()
    names = args.variants.split(",")
    sums = {name: {"steps": 0, "matrices": 0, "wall_s": 0.0} for name in names}
    for family in args.families.split(","):
        case, lattice, base = specimen(family, args.scale)
        settings = replace(base, stop_post_peak=0.2, max_lateral_strain=0.05,
                           max_wall_time=args.cap or float("inf"))
        for name in names:
            problem = path_problem(case, lattice)
            t0 = time.perf_counter()
            res = follow_path(problem, settings, implex.Settings(**VARIANTS[name]))
            wall = time.perf_counter() - t0
            problem.destroy()
            s = curve_summary(curve_rows(res.records, lattice.height, lattice.width), 0.2)
            n = len(res.records)
            for key, value in (("steps", n), ("matrices", res.factorizations),
                               ("wall_s", wall)):
                sums[name][key] += value
            print(json.dumps({"family": family, "scale": args.scale, "variant": name,
                              "steps": n, "matrices": res.factorizations,
                              "per_step": round(res.factorizations / n, 2),
                              "wall_s": round(wall, 2), "peak": round(s["peak_stress"], 3),
                              "max_out_of_balance": round(s["max_out_of_balance"], 5),
                              "energy_residual": round(s["energy_residual"], 4),
                              "complete": res.complete}), flush=True)
    for name, total in sums.items():
        print(json.dumps({"variant": name, "sum": {k: round(v, 1) for k, v in total.items()}}))


if __name__ == "__main__":
    main()
