"""The step schemes side by side on a paper specimen in uniaxial compression (150 x 300 mm
circles, seed 1, frictionless platens), each run from the same lattice in one process:

- explicit dynamics (the baseline: central difference, real mass, 1 % damping);
- IMPL-EX (one factorization per step) under lateral-expansion control, at three error
  targets (the speed-accuracy chart), and at its defaults to 20 % post-peak;
- Newton with explicit softening and lateral control (the study presets before IMPL-EX).

Each runs until the stress falls to 0.9 x its peak (the peak passed), but the one row to
20 % post-peak. Prints a Markdown table
(peak, its error against explicit dynamics; the time to the peak (the wall time at the
record of the highest stress), past it (at the first record below 0.98 x it, after it) and
of the whole run, each also over explicit dynamics' same time; steps, factorizations, max
out-of-balance, energy residual) and writes
docs/figures/schemes_speed_accuracy.png: peak error against wall time.
Run: .venv/bin/python benchmarks/bench_schemes.py [max_newton_wall_s]
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from acceptance_post_peak import row_past_peak  # noqa: E402

from ldpm_implicit.config import Case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.io.curves import curve_rows, curve_summary  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers import explicit_dynamics, implex, newton_path  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.path import PathSettings  # noqa: E402
from ldpm_implicit.tessellation import tessellate  # noqa: E402


def run(lattice, case, settings: PathSettings, own) -> dict:
    """One run from scratch (its own system) with the timing of the path alone; ``own``:
    the scheme's Settings."""
    problem = path_problem(case, lattice)
    stamps = []           # the wall time at each step's record, from the path's start

    def stamp(*_):
        stamps.append(time.perf_counter() - t0)

    t0 = time.perf_counter()
    res = follow_path(problem, settings, own, on_step=stamp)
    wall = time.perf_counter() - t0
    problem.destroy()
    s = curve_summary(curve_rows(res.records, lattice.height, lattice.width),
                      settings.stop_post_peak)
    stress = np.array([r.force for r in res.records])
    explicit = isinstance(own, explicit_dynamics.Settings)
    return {**s, "wall": wall, "steps": res.iterations if explicit else len(res.records),
            "factorizations": res.factorizations,
            "complete": res.complete, "stop": res.stop_reason,
            "to_peak": stamps[int(np.argmax(stress))],
            "past_peak": stamps[row_past_peak(stress)]}


def warm_up(lattice, case, base: PathSettings) -> None:
    """A few steps of each scheme, untimed: the compiled loops' first calls load them from
    numba's cache and the first Lanczos imports ARPACK (about 1 s in all), which would
    otherwise be charged to whichever scheme runs first."""
    for own in (explicit_dynamics.Settings(), implex.Settings(), newton_path.Settings()):
        problem = path_problem(case, lattice)
        follow_path(problem, replace(base, max_steps=3), own)
        problem.destroy()


def specimen(family: str = "circles", scale: float = 1.0):
    """The benchmark's case (the paper's ``family`` specimen, seed 1, between frictionless
    platens; its sides x ``scale``), its lattice and the settings every row starts from
    (lateral control, to 0.9 x the peak after it)."""
    sides = ({} if scale == 1.0 else
             {"specimen.width": 150.0 * scale, "specimen.height": 300.0 * scale})
    case = Case.load(ROOT / "cases" / f"paper_{family}.toml",
                     {"loading.kind": "compression", "loading.platens": "frictionless",
                      **sides})
    lattice = tessellate(case, generate_mesostructure(case)[0])
    return case, lattice, PathSettings(control="indirect", stop_post_peak=0.9, max_steps=20000)


def main() -> None:
    newton_cap = float(sys.argv[1]) if len(sys.argv) > 1 else 600.0
    case, lattice, base = specimen()
    warm_up(lattice, case, base)
    runs = {"explicit dynamics": (base, explicit_dynamics.Settings())}
    for target in (0.004, 0.002, 0.001):
        runs[f"IMPL-EX, target {target:.1%}"] = (base, implex.Settings(target=target))
    runs["IMPL-EX (defaults) to 20 % post-peak"] = (replace(base, stop_post_peak=0.2),
                                                    implex.Settings())
    runs["Newton, explicit softening"] = (
        replace(base, max_wall_time=newton_cap),
        newton_path.Settings(softening="explicit", relaxation_steps=300))
    out = {name: run(lattice, case, *s) for name, s in runs.items()}
    ref = out["explicit dynamics"]
    print(f"{lattice.n_cells} cells; to 0.9 x peak after it; reference: explicit dynamics")
    print("| scheme | peak (MPa) | peak error | to the peak (s) | / explicit | past it (s) | "
          "/ explicit | wall (s) | wall / explicit | steps | factorizations | "
          "max out-of-balance | energy residual | complete |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in out.items():
        err = r["peak_stress"] / ref["peak_stress"] - 1
        r["error"] = err
        mob = r["max_out_of_balance"]
        print(f"| {name} | {r['peak_stress']:.2f} | {err:+.2%} | {r['to_peak']:.2f} | "
              f"{r['to_peak'] / ref['to_peak']:.2f} | {r['past_peak']:.2f} | "
              f"{r['past_peak'] / ref['past_peak']:.2f} | {r['wall']:.1f} | "
              f"{r['wall'] / ref['wall']:.2f} | {r['steps']} | {r['factorizations']} | "
              f"{'-' if mob is None else f'{mob:.2%}'} | {r['energy_residual']:+.2%} | "
              f"{r['complete']} |")
    whole = out["IMPL-EX (defaults) to 20 % post-peak"]["wall"]
    print(f"IMPL-EX to 20 % post-peak / explicit dynamics: to its peak "
          f"{whole / ref['to_peak']:.2f}, past it (0.98 x) {whole / ref['past_peak']:.2f}, "
          f"to 0.9 x {whole / ref['wall']:.2f}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for name, r in out.items():
        if name == "explicit dynamics":
            ax.axvline(r["to_peak"], color="k", ls="--", lw=1,
                       label=name + " (reference): to its peak")
            ax.axvline(r["wall"], color="k", ls=":", lw=1, label="... to 0.9 x peak after it")
            continue
        # filled: the time to the peak; open, joined to it: the whole run
        (line,) = ax.plot(r["to_peak"], abs(r["error"]) * 100, "o", label=name)
        ax.plot([r["to_peak"], r["wall"]], [abs(r["error"]) * 100] * 2, "-",
                color=line.get_color(), lw=0.8)
        ax.plot(r["wall"], abs(r["error"]) * 100, "o", mfc="none", color=line.get_color())
    ax.set_xscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("wall time (s): filled, to the peak; open, the whole run\n"
                  "(to 0.9 x peak after it, or as labelled)")
    ax.set_ylabel("|peak - explicit dynamics peak| (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "figures" / "schemes_speed_accuracy.png", dpi=150)


if __name__ == "__main__":
    main()
