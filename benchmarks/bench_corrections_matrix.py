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
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_schemes import run, specimen  # noqa: E402

from ldpm_implicit.solvers import implex  # noqa: E402

VARIANTS = {"iterate3": {}, "step3": {"corrections_matrix": "step"},
            "step6": {"corrections_matrix": "step", "corrections": 6},
            "step10": {"corrections_matrix": "step", "corrections": 10},
            "anderson6": {"corrections_matrix": "anderson", "corrections": 6},
            "anderson10": {"corrections_matrix": "anderson", "corrections": 10}}
FAMILIES = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2", "rectangles_3")


def json_row(family: str, scale: float, variant: str, r: dict) -> dict:
    """One run's line (``r``: bench_schemes.run's figures)."""
    return {"family": family, "scale": scale, "variant": variant, "steps": r["steps"],
            "matrices": r["factorizations"],
            "per_step": round(r["factorizations"] / r["steps"], 2),
            "wall_s": round(r["wall"], 2), "peak": round(r["peak_stress"], 3),
            "max_out_of_balance": round(r["max_out_of_balance"], 5),
            "energy_residual": round(r["energy_residual"], 4), "complete": r["complete"]}


def add_to(sums: dict, variant: str, r: dict) -> None:
    """A run's steps, matrices and wall time into its variant's sums."""
    total = sums.setdefault(variant, {"steps": 0, "matrices": 0, "wall_s": 0.0})
    for key, value in (("steps", r["steps"]), ("matrices", r["factorizations"]),
                       ("wall_s", r["wall"])):
        total[key] += value


def print_sums(sums: dict) -> None:
    for name, total in sums.items():
        print(json.dumps({"variant": name, "sum": {k: round(v, 1) for k, v in total.items()}}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("variants", nargs="?", default=",".join(VARIANTS))
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--cap", type=float, default=None, help="a run's wall-time safety stop")
    args = ap.parse_args()
    sums: dict = {}
    for family in args.families.split(","):
        case, lattice, base = specimen(family, args.scale)
        settings = replace(base, stop_post_peak=0.2, max_lateral_strain=0.05,
                           max_wall_time=args.cap or float("inf"))
        for name in args.variants.split(","):
            r = run(lattice, case, settings, implex.Settings(**VARIANTS[name]))
            add_to(sums, name, r)
            print(json.dumps(json_row(family, args.scale, name, r)), flush=True)
    print_sums(sums)


if __name__ == "__main__":
    main()
