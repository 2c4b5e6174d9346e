"""Issue 13's acceptance, end to end: a paper-size specimen run with cases/paper_compression.toml's
overrides (IMPL-EX, lateral control) to 20 % post-peak, against an explicit-dynamics run of the
same model until it has passed its peak (0.98 x peak after it), both `ldpm run` from the
command line, timed in one run of this script, one after the other.

"Its peak" is the run's highest stress, not the first 2 % dip: an explicit run stopped at
0.98 x its running maximum stops at a dip before the peak on some specimens (ellipses_2
seed 12: 22.68 MPa at 1.12 permil, against its peak of 23.83 at 1.36). So the explicit run
goes first, untimed, to 0.9 x its peak, which gives the curve row where it first fell
below 0.98 x its peak after it; the timed run is the same run stopped at that row
(`max_steps` counts an explicit run's curve rows; it is deterministic).

Prints a Markdown table: wall times, their ratio (target <= 2), both peaks, and the implicit
run's reached-20 %, complete, max out-of-balance (<= 1 %) and energy residual (|.| <= 1 %).
Run: .venv/bin/python benchmarks/acceptance_post_peak.py [family:seed ...] [--set KEY=VALUE ...]
(default: one specimen per family with seeds the study does not use; --set: more overrides of
the IMPL-EX run, e.g. --set solver.implex_balance='"forces"')
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from ldpm_implicit.io.curves import read_curve  # noqa: E402
from ldpm_implicit.tomltable import tomllib  # noqa: E402

DEFAULT = ["circles:11", "ellipses_2:12", "ellipses_3:13", "squares:14", "rectangles_2:15",
           "rectangles_3:16"]


def overrides() -> list[str]:
    """The study's overrides as --set arguments."""
    data = tomllib.loads((ROOT / "cases" / "paper_compression.toml").read_text())
    out = []
    for table, values in data["overrides"].items():
        for key, value in values.items():
            text = json.dumps(value) if isinstance(value, str) else repr(value)
            out += ["--set", f"{table}.{key}={text}"]
    return out


def ldpm_run(family: str, seed: int, extra: list[str], out: Path) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "ldpm_implicit.cli", "run",
           str(ROOT / "cases" / f"paper_{family}.toml"), "-o", str(out), "-q",
           "--set", f"seed={seed}", *overrides(), *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False, cwd=ROOT)
    wall = time.perf_counter() - t0
    return wall, json.loads((out / "summary.json").read_text())


def row_past_peak(stress: np.ndarray) -> int:
    """The index of the first curve row below 0.98 x the highest stress, after it (the last
    row where there is none)."""
    k = int(np.argmax(stress))
    past = np.flatnonzero((np.arange(len(stress)) > k) & (stress < 0.98 * stress[k]))
    return int(past[0]) if past.size else len(stress) - 1


def explicit_past_peak(family: str, seed: int, out: Path) -> tuple[float, dict, int]:
    """The wall time of an explicit-dynamics run stopped at the curve row where it first
    fell below 0.98 x its peak after it, its summary, and that row."""
    explicit = ["--set", 'solver.scheme="explicit_dynamics"']
    _, whole = ldpm_run(family, seed, explicit + ["--set", "solver.stop_post_peak=0.9"],
                        out / "to_0.9")
    curve = read_curve(out / "to_0.9" / "curve.csv")
    row = int(curve["step"][row_past_peak(curve["axial_stress"])])
    wall, summary = ldpm_run(family, seed, explicit + ["--set", "solver.stop_post_peak=0.9",
                                                       "--set", f"solver.max_steps={row}"],
                             out / "timed")
    if summary.get("peak_stress") != whole.get("peak_stress"):
        raise SystemExit(f"{family} seed {seed}: the timed explicit run is not the same run")
    return wall, summary, row


def main(specimens: list[str], extra: list[str] | None = None) -> None:
    print("| specimen | IMPL-EX to 20 % post-peak (s) | explicit dynamics past the peak (s) | "
          "ratio | peak IMPL-EX / explicit (MPa) | reached 20 % | complete | "
          "max out-of-balance | energy residual | steps |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for item in specimens:
        family, seed = item.split(":")
        with tempfile.TemporaryDirectory() as tmp:
            wi, si = ldpm_run(family, int(seed), extra or [], Path(tmp) / "implex")
            we, se, _ = explicit_past_peak(family, int(seed), Path(tmp) / "explicit")
        reached = bool(si.get("reached_20pct_post_peak"))
        mob = si.get("max_out_of_balance")
        print(f"| {family} seed {seed} | {wi:.1f} | {we:.1f} | {wi / we:.2f} | "
              f"{si['peak_stress']:.2f} / {se['peak_stress']:.2f} | {reached} | "
              f"{si.get('complete')} | {'-' if mob is None else f'{mob:.2%}'} | "
              f"{si.get('energy_residual', float('nan')):+.2%} | {si.get('steps')} |",
              flush=True)


def split_sets(args: list[str]) -> tuple[list[str], list[str]]:
    """The family:seed arguments and the --set KEY=VALUE pairs (as ldpm run arguments)."""
    specimens, sets = [], []
    items = iter(args)
    for a in items:
        if a == "--set":
            sets += ["--set", next(items)]
        else:
            specimens.append(a)
    return specimens, sets


if __name__ == "__main__":
    specimens, sets = split_sets(sys.argv[1:])
    main(specimens or DEFAULT, sets)
