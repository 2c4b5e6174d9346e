"""What ``[solver.newton] stall_iterations`` saves and what it moves, on the Newton scenes of
``ldpm calibrate``'s example and the quick size-effect beams (docs/solvers.md, "A stalled
step given up").

Each scene is run at each stall window W (0: off, the default), every run in its own folder
under OUT, and each W compared with W = 0: the factorizations and the runs' own wall time
summed, how many runs took another path (any row of curve.csv but its ``iterations``
column differs), the largest change of a peak and of a beam's work of fracture, the loose
steps and the runs that did not finish. A beam whose control jumped over its softening is
run again under CMOD (``calibration.traced_run``), as ``ldpm calibrate`` and
cases/validation.py run it.
``--full``: the validation's beams instead (cases/validation.py, section 1: D = 40, 93, 215 mm,
4-10 mm aggregates, seed 1, Table 1's facets).
Run: .venv/bin/python benchmarks/bench_newton_stall.py OUT [--full] [W ...]   (default W: 10 20 40)
"""

from __future__ import annotations

import csv
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit import Case  # noqa: E402
from ldpm_implicit.calibration import traced_run  # noqa: E402

CAL = ROOT / "cases" / "calibration"
# the example's first two rounds (its start, then the round whose beam needed CMOD)
ROUNDS = ({"material.l_t": 100.0},
          {"material.sigma_t": 3.809094988477909, "material.l_t": 182.37603431073768,
           "material.r_st": 1.5312797260644762})


def scenes(full: bool = False):
    """(name, case_of(extra) -> Case) of every scene the benchmark runs."""
    out = []
    for k, over in enumerate(() if full else ROUNDS, 1):
        for name in ("tension", "beam"):
            out.append((f"calibration {name} round {k}",
                        lambda extra, name=name, over=over: Case.load(CAL / f"{name}.toml",
                                                                      {**over, **extra})))
    spec = importlib.util.spec_from_file_location("size_effect",
                                                  ROOT / "cases" / "size_effect.py")
    se = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(se)
    for depth in (40.0, 93.0, 215.0) if full else (20.0, 40.0, 80.0):
        data = se.beam(depth, se.FULL if full else se.QUICK, 1)
        out.append((f"size-effect beam D = {depth:g}",
                    lambda extra, data=data: Case.from_dict(data, extra, name=data["name"])))
    return out


def _rows(folder: Path) -> list[list[str]]:
    with open(folder / "curve.csv") as fh:
        rows = list(csv.reader(fh))
    k = rows[0].index("iterations")
    return [r[:k] + r[k + 1:] for r in rows]


def main() -> None:
    out = Path(sys.argv[1])
    full = "--full" in sys.argv[2:]
    windows = [int(w) for w in sys.argv[2:] if w != "--full"] or [10, 20, 40]
    runs, results = scenes(full), {}
    for w in [0, *windows]:
        for name, case_of in runs:
            folder = out / f"W{w}" / name.replace(" ", "_").replace("=", "")
            s, where = traced_run(lambda extra, case_of=case_of, w=w: case_of(
                {**extra, "solver.newton.stall_iterations": w}), folder, resume=True)
            results[w, name] = (s, where)
    print("| W | factorizations | runs' wall (s) | runs on another path | largest peak change "
          "| largest work-of-fracture change | loose steps | not finished |")
    print("|---|---|---|---|---|---|---|---|")
    names = [n for n, _ in runs]
    for w in [0, *windows]:
        fac = sum(results[w, n][0]["factorizations"] for n in names)
        wall = sum(results[w, n][0]["wall_time_s"] for n in names)
        other, dpeak, dwork = 0, 0.0, 0.0
        for n in names:
            s, where = results[w, n]
            s0, where0 = results[0, n]
            other += where.name != where0.name or _rows(where) != _rows(where0)
            p, p0 = s.get("peak_load") or s["peak_stress"], s0.get("peak_load") or s0["peak_stress"]
            dpeak = max(dpeak, abs(p / p0 - 1))
            if s0.get("work_of_fracture"):
                dwork = max(dwork, abs(s["work_of_fracture"] / s0["work_of_fracture"] - 1))
        loose = sum(results[w, n][0].get("loose_steps") or 0 for n in names)
        unfinished = sum(results[w, n][0]["status"] != "finished" for n in names)
        print(f"| {w} | {fac} | {wall:.1f} | {other} of {len(names)} | {dpeak:.2e} | "
              f"{dwork:.2e} | {loose} | {unfinished} |")


if __name__ == "__main__":
    main()
