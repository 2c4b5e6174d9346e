"""How far a rounding-level change moves the IMPL-EX run to 20 % post-peak of the speed
benchmark's specimen (the paper circles specimen, seed 1, frictionless platens; as
bench_schemes.py), against one explicit-dynamics run's time to its peak in the same process.

The runs differ only in the step control's error target, multiplied by 1 + k 1e-12 (k = 0 is
the default): every step length moves in its last digits, as another CPU, BLAS or summation
order moves it. Up to the peak such runs agree; past it each may take another branch through
its local snap-backs, so its time to 20 % post-peak is a sample of a spread, not one number.
Prints one row per run (peak, its time over explicit dynamics' time to its peak, wall to
20 %, its ratio to that time, steps, factorizations, ms per factorization, energy residual,
whether it reached 20 %) and the median and range of the ratio.
Run: .venv/bin/python benchmarks/bench_rounding_spread.py [n_runs (default 6)]
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from bench_schemes import run, specimen, warm_up  # noqa: E402

from ldpm_implicit.solvers import explicit_dynamics, implex  # noqa: E402


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 6
    case, lattice, base = specimen()
    warm_up(lattice, case, base)
    ref = run(lattice, case, base, explicit_dynamics.Settings())
    target = implex.Settings().target
    print(f"explicit dynamics: to its peak {ref['to_peak']:.2f} s, peak "
          f"{ref['peak_stress']:.2f} MPa")
    print("| k (target x (1 + k 1e-12)) | peak (MPa) | to the peak / explicit | wall to 20 % (s) "
          "| / explicit to its peak | steps | factorizations | ms a factorization | "
          "energy residual | reached 20 % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ratios = []
    for k in range(n):
        r = run(lattice, case, replace(base, stop_post_peak=0.2),
                implex.Settings(target=target * (1 + k * 1e-12)))
        ratio = r["wall"] / ref["to_peak"]
        ratios.append(ratio)
        print(f"| {k} | {r['peak_stress']:.3f} | {r['to_peak'] / ref['to_peak']:.2f} | "
              f"{r['wall']:.1f} | {ratio:.2f} | {r['steps']} | {r['factorizations']} | "
              f"{1e3 * r['wall'] / r['factorizations']:.2f} | {r['energy_residual']:+.2%} | "
              f"{r['reached_20pct_post_peak']} |", flush=True)
    print(f"to 20 % / explicit to its peak: median {np.median(ratios):.2f}, "
          f"{min(ratios):.2f}-{max(ratios):.2f} over {n} runs")


if __name__ == "__main__":
    main()
