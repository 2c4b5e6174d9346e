"""IMPL-EX's optional dynamic passage after ``stuck_steps`` steps in a row over the tolerance
past the peak (``[solver.implex] stuck_steps``, off by default), on the speed benchmark's
specimen (bench_schemes.py: the paper circles specimen, seed 1, frictionless platens) to
20 % post-peak, against explicit dynamics to its peak, every run from the same lattice in one
process: does crossing the softening plateau dynamically take the factorizations away?
Prints a Markdown table (wall time, its ratio to explicit dynamics' time to its peak, steps,
factorizations a step, marked steps, max out-of-balance, energy residual, jump work, the
work to 20 % post-peak).
Run: .venv/bin/python benchmarks/bench_stuck_steps.py [k ...]   (default k: 0 2 3 5 10)
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_schemes import run, specimen, warm_up  # noqa: E402

from ldpm_implicit.solvers import explicit_dynamics, implex  # noqa: E402


def main() -> None:
    ks = [int(k) for k in sys.argv[1:]] or [0, 2, 3, 5, 10]
    case, lattice, base = specimen()
    warm_up(lattice, case, base)
    ref = run(lattice, case, base, explicit_dynamics.Settings())
    print(f"explicit dynamics: peak {ref['peak_stress']:.3f} MPa, to its peak "
          f"{ref['to_peak']:.2f} s")
    print("| stuck_steps | peak (MPa) | wall to 20 % post-peak (s) | / explicit to its peak "
          "| steps | factorizations a step | marked steps | max out-of-balance | "
          "energy residual | jump work | work to 20 % (N mm/mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for k in ks:
        r = run(lattice, case, replace(base, stop_post_peak=0.2),
                implex.Settings(stuck_steps=k))
        print(f"| {k or 'off'} | {r['peak_stress']:.3f} | {r['wall']:.2f} | "
              f"{r['wall'] / ref['to_peak']:.2f} | {r['steps']} | "
              f"{r['factorizations'] / r['steps']:.2f} | {r['jump_steps']} | "
              f"{r['max_out_of_balance']:.2%} | {r['energy_residual']:+.2%} | "
              f"{r['jump_work_fraction']:+.2%} | {r['energy_to_20pct_post_peak']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
