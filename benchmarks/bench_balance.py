"""IMPL-EX's two out-of-balance measures side by side ([solver] implex_balance; docs/solvers.md,
"The out-of-balance of the rotations"): paper specimens run with cases/paper_compression.toml's
overrides to 20 % post-peak, once with "dofs" (the default: each DOF's residual, a cell's
moment in N mm/mm) and once with "forces" (the moments over the cells' radii of gyration),
and once in explicit dynamics to 0.9 x its peak for the reference peak. All `ldpm run`,
timed end to end in one run of this script, one after the other.

Prints a Markdown table per specimen and measure: wall time (and forces / dofs), steps,
factorizations, peak and its error against explicit dynamics, reached 20 %, max
out-of-balance (in the run's own measure), marked steps and energy residual.
Run: .venv/bin/python benchmarks/bench_balance.py [family:seed ...]
(default: the acceptance specimens of benchmarks/acceptance_post_peak.py)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from acceptance_post_peak import DEFAULT, ldpm_run  # noqa: E402

MEASURES = ("dofs", "forces")


def main(specimens: list[str]) -> None:
    print("| specimen | measure | wall (s) | forces / dofs | steps | factorizations | "
          "peak (MPa) | vs explicit | reached 20 % | max out-of-balance | marked | "
          "energy residual |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for item in specimens:
        family, seed = item.split(":")
        with tempfile.TemporaryDirectory() as tmp:
            _, ref = ldpm_run(family, int(seed), ["--set", 'solver.scheme="explicit_dynamics"',
                                                  "--set", "solver.stop_post_peak=0.9"],
                              Path(tmp) / "explicit")
            runs = {m: ldpm_run(family, int(seed),
                                ["--set", f'solver.implex_balance="{m}"'], Path(tmp) / m)
                    for m in MEASURES}
        for m, (wall, s) in runs.items():
            mob = s.get("max_out_of_balance")
            print(f"| {family} seed {seed} | {m} | {wall:.1f} | "
                  f"{wall / runs['dofs'][0]:.2f} | {s.get('steps')} | "
                  f"{s.get('factorizations')} | {s['peak_stress']:.2f} | "
                  f"{s['peak_stress'] / ref['peak_stress'] - 1:+.2%} | "
                  f"{bool(s.get('reached_20pct_post_peak'))} | "
                  f"{'-' if mob is None else f'{mob:.2%}'} | {s.get('jump_steps')} | "
                  f"{s.get('energy_residual', float('nan')):+.2%} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
