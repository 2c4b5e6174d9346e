"""Issue 13's acceptance criteria on every specimen of a finished `make study` (default
out/study): each specimen is run again with explicit dynamics of the same model to 0.9 x its
peak (`ldpm run`, the study's overrides, two at a time as the study runs them), and its time
past the peak is estimated from its rows (an explicit step costs the same all along): the
set-up and outputs (the process's wall time less the run's) plus the run's wall time x the
share of its rows up to the first below 0.98 x its highest stress after it. The IMPL-EX time
is the study's wall time for the specimen plus the same set-up and outputs.

Prints a Markdown table (ratio, energy residual, max out-of-balance, reached 20 %, pass) and
the number of specimens that meet all four criteria (ratio <= 2, |energy residual| <= 1 %,
max out-of-balance <= 1 %, complete at 20 % post-peak). An estimate: the study's specimens
share the cores, so both times are taken under the same load, not on an idle machine
(benchmarks/acceptance_post_peak.py times one specimen end to end, idle).
Run: .venv/bin/python benchmarks/acceptance_study.py [STUDY_DIR]
"""

from __future__ import annotations

import json
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from acceptance_post_peak import ldpm_run, row_past_peak  # noqa: E402

from ldpm_implicit.io.curves import read_curve  # noqa: E402


def explicit_past_peak(family: str, seed: int, out: Path) -> tuple[float, float]:
    """The estimated end-to-end time (s) of an explicit-dynamics run until it has passed its
    peak (its first row below 0.98 x its highest stress after it), and its set-up and
    outputs' share (s)."""
    wall, summary = ldpm_run(family, seed, ["--set", 'solver.scheme="explicit_dynamics"',
                                            "--set", "solver.stop_post_peak=0.9"], out)
    stress = read_curve(out / "curve.csv")["axial_stress"]
    row = row_past_peak(stress)
    run = summary["wall_time_s"]
    return (wall - run) + run * (row + 1) / len(stress), wall - run


def main(study: Path) -> None:
    specimens = sorted((p.parent.parent.name, int(p.parent.name.split("_")[1]), p)
                       for p in study.glob("*/seed_*/summary.json"))
    if not specimens:
        raise SystemExit(f"{study}: no specimens (run `make study` first)")
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(2) as pool:
        times = list(pool.map(lambda s: explicit_past_peak(s[0], s[1],
                                                           Path(tmp) / f"{s[0]}_{s[1]}"),
                              specimens))
    print("| specimen | IMPL-EX (s) | explicit past the peak (s) | ratio | energy residual | "
          "max out-of-balance | reached 20 % | pass |")
    print("|---|---|---|---|---|---|---|---|")
    passed = 0
    for (family, seed, path), (explicit, overhead) in zip(specimens, times):
        s = json.loads(path.read_text())
        implex = s["wall_time_s"] + overhead
        ratio = implex / explicit
        ok = (ratio <= 2.0 and abs(s["energy_residual"]) <= 0.01
              and s["max_out_of_balance"] <= 0.01 and s["complete"]
              and bool(s["reached_20pct_post_peak"]))
        passed += ok
        print(f"| {family} seed {seed} | {implex:.1f} | {explicit:.1f} | {ratio:.2f} | "
              f"{s['energy_residual']:+.2%} | {s['max_out_of_balance']:.2%} | "
              f"{bool(s['reached_20pct_post_peak'])} | {ok} |")
    print(f"\nall four criteria met on {passed} of {len(specimens)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "out" / "study")
