"""Where IMPL-EX's curve falls to 20 % post-peak, against its step: the speed benchmark's
specimen (bench_schemes.specimen: the paper circles specimen, seed 1, frictionless platens,
lateral control) to 20 % post-peak or the 5 % lateral stop, with the step control divided
by each K (target, softening_target and max_growth over K, as tests/test_schemes.py halves
it), one run each. Prints a Markdown row a run: steps, wall, peak, the load at 2 ... 32 x
the peak's lateral strain over the peak, where the run ended (x the peak's lateral strain),
the lowest load after the peak, the study's finding (ii) measures (io/curves.py: the
post-peak energy to 20 % and the softening modulus against the lateral strain) and the power
study's two (io/post_peak.py: dissipated to 3 x the peak's lateral strain, the mean
stiff-machine envelope to 1.5 x the peak strain).
Run: .venv/bin/python benchmarks/bench_final_drop.py [--divide 1,2,4,8,16] [--family squares]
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

from ldpm_implicit.io import post_peak  # noqa: E402
from ldpm_implicit.io.curves import CURVE_COLUMNS, curve_rows, curve_summary  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import implex  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402

MULTIPLES = (2, 4, 8, 16, 32)        # x the lateral strain at the peak


def run(case, lattice, settings, k: float) -> dict:
    """IMPL-EX with its step control divided by k: the loads at MULTIPLES (None: not
    reached), where it ended and its lowest load after the peak, each over the peak."""
    ix = implex.Settings()
    own = replace(ix, target=ix.target / k, softening_target=ix.softening_target / k,
                  max_growth=ix.max_growth / k)
    problem = path_problem(case, lattice)
    t0 = time.perf_counter()
    res = follow_path(problem, settings, own)
    wall = time.perf_counter() - t0
    problem.destroy()
    rows = curve_rows(res.records, lattice.height, lattice.width)     # curve.csv's rows
    curve = {name: np.array([r[j] for r in rows], dtype=float)
             for j, name in enumerate(CURVE_COLUMNS) if name != "control"}
    force, lateral = curve["axial_stress"], curve["lateral_strain"]
    p = int(np.argmax(force))
    at = {}
    for m in MULTIPLES:
        past = np.flatnonzero(lateral >= m * lateral[p])
        at[m] = float(force[past[0]] / force[p]) if len(past) else None
    # the study's finding (ii) measures (curve_summary: the work from the peak to 20 % of it,
    # the softening modulus against the lateral strain) and the power study's two
    # (io/post_peak.py), as a run's summary.json and the power study read them
    summary = curve_summary(rows, 0.2)
    power = post_peak.post_peak_measures(curve)
    measures = {key: summary[key] for key in ("post_peak_energy", "softening_modulus_lateral")}
    measures |= {key: power[key] for key in ("dissipated_to_lateral_3", "envelope_mean_to_1.5")}
    return {"k": k, "steps": len(res.records), "wall": wall, "peak": float(force[p]), "at": at,
            **measures,
            "end": float(lateral[-1] / lateral[p]), "lowest": float(force[p:].min() / force[p]),
            "stop": res.stop_reason}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--divide", default="1,2,4,8,16")
    ap.add_argument("--family", default="circles",
                    help="cases/paper_FAMILY.toml (seed 1), as the speed specimen is set up")
    a = ap.parse_args()
    case, lattice, base = specimen(a.family)
    settings = replace(base, stop_post_peak=0.2, max_lateral_strain=0.05, max_steps=200000)
    print("| step control / K | steps | wall (s) | peak (MPa) | "
          + " | ".join(f"at {m} x" for m in MULTIPLES)
          + " | ended at (x the peak's lateral strain) | lowest | post-peak energy to 20 % "
          "(N mm/mm) | softening modulus, lateral (MPa) | dissipated, peak to 3 x its "
          "lateral strain (N mm/mm) | mean envelope to 1.5 x peak strain / peak | stop |")
    print("|---" * (11 + len(MULTIPLES)) + "|")
    for k in (float(x) for x in a.divide.split(",")):
        r = run(case, lattice, settings, k)
        cells = " | ".join("-" if r["at"][m] is None else f"{r['at'][m]:.2f}" for m in MULTIPLES)
        energy, modulus = (("-" if r[key] is None else f"{r[key]:.0f}")
                           for key in ("post_peak_energy", "softening_modulus_lateral"))
        print(f"| {k:g} | {r['steps']} | {r['wall']:.1f} | {r['peak']:.2f} | {cells} | "
              f"{r['end']:.1f} | {r['lowest']:.2f} | {energy} | {modulus} | "
              f"{r['dissipated_to_lateral_3']:.0f} | {r['envelope_mean_to_1.5']:.3f} | "
              f"{r['stop']} |", flush=True)


if __name__ == "__main__":
    main()
