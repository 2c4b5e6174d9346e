"""The default control in tension over seeds (issue 35, item 7): small uniaxial tension
specimens (50 x 100 mm, 3-6 mm aggregates, bonded platens) with the case defaults (Newton,
dissipation control), seeds 31-50 by default. Prints a row per seed: status, stop reason,
peak, steps, marked jumps, energy residual, the control hand-overs, wall time; exits 1 if
any seed did not finish.

Run: .venv/bin/python benchmarks/tension_seeds.py [first last]   (about 4 minutes on 2 cores)
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit import Case, run  # noqa: E402

OVERRIDES = {"specimen.width": 50.0, "specimen.height": 100.0, "aggregates.d_min": 3.0,
             "aggregates.d_max": 6.0, "loading.kind": "tension", "loading.platens": "bonded",
             "solver.max_wall_time": 300.0}    # a safety stop: marks the run incomplete


def one(seed: int) -> tuple:
    case = Case.load(ROOT / "cases" / "paper_circles.toml", {**OVERRIDES, "seed": seed})
    t0 = time.perf_counter()
    s = run(case).summary
    handovers = sum("from here" in f for f in s.get("failures", []))
    return (seed, s["status"], s.get("stop_reason"), s.get("peak_stress"), s["steps"],
            s.get("jump_steps"), s.get("energy_residual"), handovers,
            time.perf_counter() - t0)


def main(first: int = 31, last: int = 50) -> int:
    print("| seed | status | stop reason | peak (MPa) | steps | jumps | energy residual | "
          "hand-overs | wall (s) |\n|---|---|---|---|---|---|---|---|---|")
    bad = 0
    with ProcessPoolExecutor(2) as pool:
        for seed, status, why, peak, steps, jumps, residual, hand, wall in pool.map(
                one, range(first, last + 1)):
            bad += status != "finished"
            print(f"| {seed} | {status} | {why} | {peak:.4f} | {steps} | {jumps} | "
                  f"{residual:+.2%} | {hand} | {wall:.1f} |", flush=True)
    print(f"{last - first + 1 - bad} of {last - first + 1} finished")
    return int(bad > 0)


if __name__ == "__main__":
    sys.exit(main(*map(int, sys.argv[1:3])))
