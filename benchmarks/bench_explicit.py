"""The explicit-dynamics baseline at its best (issue 33, item 1), on the paper circles specimen
(seed 1, 552 cells, frictionless platens, lateral gauge), in one process:

- omega_max of M^-1 K by Lanczos (the scheme's stable step) against the Gershgorin bound
  (the relaxation passages');
- ``scheme = "explicit_dynamics"`` to 0.9 x its peak after it at safety 0.8 (the default),
  0.6, 0.5 and 0.3 of 2 / omega_max, and at a quarter of the loading rate: steps, ms a step
  (the path's loop with its Lanczos, one run each), the peak (its convergence in the time
  step and the rate);
- if ``--plain`` names shared/tools/explicit_baseline.py, that plain-numpy run of the same
  model (its own specimen case, cases/paper_circles_stiff_machine.toml: the same
  mesostructure) to 0.9 x its peak after it, as a separate process, its ms a step read from
  its JSON.

Prints a Markdown table. Run: .venv/bin/python benchmarks/bench_explicit.py
[--plain ../shared/tools/explicit_baseline.py]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from ldpm_implicit.config import Case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import explicit_dynamics  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.path import PathSettings  # noqa: E402
from ldpm_implicit.tessellation import tessellate  # noqa: E402


def plain_baseline(script: str) -> dict:
    """The plain-numpy baseline's JSON (its default case and rate, 1 % damping as ours)."""
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "LDPM_CHECKOUT": str(ROOT)}
        subprocess.run([sys.executable, script, "--outdir", out, "--stop-post-peak", "0.9",
                        "--zeta", "0.01", "--tag", "plain"], cwd=ROOT, env=env, check=True,
                       capture_output=True)
        return json.loads((Path(out) / "plain.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plain", default=None, help="path of explicit_baseline.py")
    args = ap.parse_args()
    case = Case.load(ROOT / "cases" / "paper_circles.toml",
                     {"loading.kind": "compression", "loading.platens": "frictionless"})
    lattice = tessellate(case, generate_mesostructure(case)[0])
    problem = path_problem(case, lattice)
    system = problem.system
    asm = system.assembler
    driven = int(np.flatnonzero(system.model.load_direction)[0])
    dyn = asm.free[asm.free != driven]
    t0 = time.perf_counter()
    w_lanczos = explicit_dynamics.omega_max(system, problem.masses, dyn)
    t_lanczos = time.perf_counter() - t0
    w_gersh = explicit_dynamics.omega_gershgorin(system, problem.masses, dyn)
    problem.destroy()
    print(f"{lattice.n_cells} cells; omega_max {w_lanczos:.4g} rad/s by Lanczos "
          f"({1e3 * t_lanczos:.0f} ms), Gershgorin bound {w_gersh:.4g} "
          f"(ratio {w_lanczos / w_gersh:.3f})")
    print("| run | safety | periods per permil | steps | ms a step | loop (s) | peak (MPa) |")
    print("|---|---|---|---|---|---|---|")
    settings = PathSettings(control="indirect", stop_post_peak=0.9, max_steps=20000)
    # (a short run first: the compiled loops' first call loads them from numba's cache)
    follow_path(path_problem(case, lattice), PathSettings(control="indirect", max_steps=5),
                explicit_dynamics.Settings())
    for safety, periods in ((0.8, 15.0), (0.6, 15.0), (0.5, 15.0), (0.3, 15.0), (0.8, 60.0)):
        problem = path_problem(case, lattice)
        t0 = time.perf_counter()
        res = follow_path(problem, settings, explicit_dynamics.Settings(
            safety=safety, periods_per_permil=periods))
        wall = time.perf_counter() - t0
        problem.destroy()
        print(f"| explicit_dynamics | {safety} | {periods:g} | {res.iterations} | "
              f"{1e3 * wall / res.iterations:.3f} | {wall:.2f} | "
              f"{res.peak_force / lattice.width:.3f} |")
    if args.plain:
        info = plain_baseline(args.plain)
        peak = info["milestones"]["peak"]["stress"]
        # (its cells' own polar moments, ours the disc's of their area: its omega_max is
        # lower, its step longer)
        print(f"| plain numpy (explicit_baseline.py; omega_max {info['omega_max']:.4g}) | 0.8 | "
              f"{info['t_peak_over_Tax']:.0f} axial periods to 1.52 permil | {info['steps']} | "
              f"{info['wall_per_step_ms']:.3f} | {info['wall_s']:.2f} | {peak:.3f} |")


if __name__ == "__main__":
    main()
