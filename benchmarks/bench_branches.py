"""Two branches of one beam's path (docs/adaptive.md): the full lattice of a notched beam
(bench_adaptive.py's set-up) run with Newton's step growth factor ``[solver.newton] grow``
of 1.4, 1.5 (the default) and 1.6, each in its own process: the peak each run reaches. A
beam whose peak moves by more than the adaptive model's error between these runs has no
single full-lattice peak to compare that error with.

Run: .venv/bin/python benchmarks/bench_branches.py OUT [--depth 500] [--seed 2]
[--grow 1.4,1.5,1.6]; prints one JSON line a run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))


def one(out: Path, depth: float, seed: int, grow: float) -> dict:
    from bench_adaptive import beam_case

    from ldpm_implicit import Case, api

    case = beam_case(depth, seed, "full", 0.5)
    data = {**case.data, "solver": {**case.data.get("solver", {}), "newton": {"grow": grow}}}
    case = Case.from_dict(data, name=case.name)
    s = api.run(case, out / f"D{depth:g}_s{seed}_grow{grow:g}", overwrite=True,
                allow_large=True).summary
    return {"depth": depth, "seed": seed, "grow": grow, "status": s["status"],
            "peak_load": s["peak_load"], "steps": s["steps"],
            "wall_s": s["wall_time_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--depth", type=float, default=500.0)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--grow", default="1.4,1.5,1.6")
    ap.add_argument("--one", type=float)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.one is not None:
        print(json.dumps(one(a.out, a.depth, a.seed, a.one)), flush=True)
        return
    for g in a.grow.split(","):
        r = subprocess.run([sys.executable, __file__, str(a.out), "--depth", str(a.depth),
                            "--seed", str(a.seed), "--one", g], capture_output=True, text=True)
        print(r.stdout.strip().splitlines()[-1] if r.returncode == 0 else
              f"grow {g}: failed\n{r.stderr[-2000:]}", flush=True)


if __name__ == "__main__":
    main()
