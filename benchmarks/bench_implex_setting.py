"""One IMPL-EX setting swept on the speed benchmark's specimen (bench_schemes.py: the paper
circles specimen, seed 1, frictionless platens; ``--scale``: its sides x that) to 20 %
post-peak, against explicit dynamics to its peak, every run from the same lattice in one
process. The default sweep is the optional dynamic passage after ``stuck_steps`` steps in a
row over the tolerance past the peak (``[solver.implex] stuck_steps``, off by default): does
crossing the softening plateau dynamically take the factorizations away? ``--setting
max_growth 50 100 200``: the longest step, x the control's first. Prints a Markdown table
(wall time, its ratio to explicit dynamics' time to its peak, steps, factorizations a step,
marked steps, max out-of-balance, energy residual, jump work, the work to 20 % post-peak).
Run: .venv/bin/python benchmarks/bench_implex_setting.py [--setting NAME] [--scale S]
[value ...]   (default: stuck_steps 0 2 3 5 10)
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_schemes import run, specimen, warm_up  # noqa: E402

from ldpm_implicit.solvers import explicit_dynamics, implex  # noqa: E402

DEFAULT_VALUES = {"stuck_steps": ["0", "2", "3", "5", "10"]}


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    defaults = implex.Settings()
    numeric = sorted(f.name for f in fields(defaults)
                     if isinstance(getattr(defaults, f.name), (int, float))
                     and not isinstance(getattr(defaults, f.name), bool))
    ap.add_argument("--setting", default="stuck_steps", choices=numeric,
                    help="the [solver.implex] setting swept (a number)")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="the specimen's sides x this (default 1: the paper's 150 x 300 mm)")
    ap.add_argument("values", nargs="*", help="its values (default for stuck_steps: "
                                              "0 2 3 5 10; else its default alone)")
    args = ap.parse_args(argv)
    kind = type(getattr(defaults, args.setting))
    raw = args.values or DEFAULT_VALUES.get(args.setting, [str(getattr(defaults, args.setting))])
    try:
        args.values = [kind(v) for v in raw]     # an int setting takes whole numbers
        for v in args.values:
            implex.Settings(**{args.setting: v})       # its range checked here
    except ValueError as err:
        ap.error(f"{args.setting}: {err}")
    if args.scale <= 0:
        ap.error(f"--scale: must be > 0, not {args.scale}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    name = args.setting
    case, lattice, base = specimen(scale=args.scale)
    warm_up(lattice, case, base)
    ref = run(lattice, case, base, explicit_dynamics.Settings())
    print(f"{lattice.n_cells} cells; explicit dynamics: peak {ref['peak_stress']:.3f} MPa, "
          f"to its peak {ref['to_peak']:.2f} s")
    print(f"| {name} | peak (MPa) | wall to 20 % post-peak (s) | / explicit to its peak "
          "| steps | factorizations a step | marked steps | max out-of-balance | "
          "energy residual | jump work | work to 20 % (N mm/mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for v in args.values:
        r = run(lattice, case, replace(base, stop_post_peak=0.2),
                implex.Settings(**{name: v}))
        label = "off" if name == "stuck_steps" and v == 0 else f"{v:g}"
        print(f"| {label} | {r['peak_stress']:.3f} | {r['wall']:.2f} | "
              f"{r['wall'] / ref['to_peak']:.2f} | {r['steps']} | "
              f"{r['factorizations'] / r['steps']:.2f} | {r['jump_steps']} | "
              f"{r['max_out_of_balance']:.2%} | {r['energy_residual']:+.2%} | "
              f"{r['jump_work_fraction']:+.2%} | {r['energy_to_20pct_post_peak']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
