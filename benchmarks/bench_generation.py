"""Generation + placement wall time: each paper family, and a 4 x 4 larger rectangles_3 specimen.

Run: .venv/bin/python benchmarks/bench_generation.py   (prints a Markdown table)
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.config import read_case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402

FAMILIES = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2", "rectangles_3")


def timed(case, repeats: int = 3):
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        meso, _ = generate_mesostructure(case)
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return meso, best


def main() -> None:
    print("| specimen | particles | fraction | wall time (s, best of 3) |")
    print("|---|---|---|---|")
    base = {}
    for fam in FAMILIES:
        case = read_case(ROOT / "cases" / f"paper_{fam}.toml")
        meso, dt = timed(case)
        base[fam] = dt
        print(f"| {fam} 150 x 300 mm | {meso.n} | {meso.fraction:.4f} | {dt:.2f} |")
    for fam in ("circles", "rectangles_3"):
        case = read_case(ROOT / "cases" / f"paper_{fam}.toml")
        big = dataclasses.replace(case, specimen=dataclasses.replace(
            case.specimen, width=4 * case.specimen.width, height=4 * case.specimen.height))
        meso, dt = timed(big, repeats=1)
        print(f"| {fam} 600 x 1200 mm (4 x 4) | {meso.n} | {meso.fraction:.4f} | {dt:.2f} "
              f"(= {dt / base[fam]:.1f} x) |")


if __name__ == "__main__":
    main()
