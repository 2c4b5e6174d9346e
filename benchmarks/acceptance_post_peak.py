"""Issue 13's acceptance, end to end: a paper-size specimen run with cases/paper_compression.toml's
overrides (IMPL-EX, lateral control) to 20 % post-peak, against an explicit-dynamics run of the
same model until it has passed its peak (0.98 x peak after it), both `ldpm run` from the
command line, timed in one run of this script, one after the other.

Prints a Markdown table: wall times, their ratio (target <= 2), and the implicit run's
reached-20 %, complete, max out-of-balance (<= 1 %) and energy residual (|.| <= 1 %).
Run: .venv/bin/python benchmarks/acceptance_post_peak.py [family:seed ...]
(default: one specimen per family with seeds the study does not use)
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


def main(specimens: list[str]) -> None:
    print("| specimen | IMPL-EX to 20 % post-peak (s) | explicit dynamics past the peak (s) | "
          "ratio | reached 20 % | complete | max out-of-balance | energy residual | steps |")
    print("|---|---|---|---|---|---|---|---|---|")
    for item in specimens:
        family, seed = item.split(":")
        with tempfile.TemporaryDirectory() as tmp:
            wi, si = ldpm_run(family, int(seed), [], Path(tmp) / "implex")
            we, _ = ldpm_run(family, int(seed), ["--set", 'solver.scheme="explicit_dynamics"',
                                                 "--set", "solver.stop_post_peak=0.98"],
                             Path(tmp) / "explicit")
        reached = bool(si.get("reached_20pct_post_peak"))
        mob = si.get("max_out_of_balance")
        print(f"| {family} seed {seed} | {wi:.1f} | {we:.1f} | {wi / we:.2f} | {reached} | "
              f"{si.get('complete')} | {'-' if mob is None else f'{mob:.2%}'} | "
              f"{si.get('energy_residual', float('nan')):+.2%} | {si.get('steps')} |",
              flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
