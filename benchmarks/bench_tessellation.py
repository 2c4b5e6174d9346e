"""Tessellation speed and accuracy.

1. Wall time of the grid tessellation of one paper specimen at the default spacing, and of a
   4 x 4 larger one; the classic tessellation for reference.
2. Speed-accuracy chart (docs/tessellation_speed_accuracy.png): as the spacing varies, wall
   time against (a) containment (worst aggregate) and (b) facet-geometry errors (total facet
   length, cell areas) relative to the finest spacing.

Run: .venv/bin/python benchmarks/bench_tessellation.py   (prints Markdown tables)
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.config import read_case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.tessellation import classic_tessellation, grid_tessellation  # noqa: E402
from ldpm_implicit.tessellation.quality import containment  # noqa: E402


def best_time(fn, repeats=3):
    best, out = None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return out, best


def timing_table() -> None:
    print("| specimen | spacing (mm) | grid points | facets | grid (s) | classic (s) |")
    print("|---|---|---|---|---|---|")
    base = {}
    for fam, scale in (("circles", 1), ("ellipses_3", 1), ("rectangles_3", 1),
                       ("ellipses_3", 4)):
        case = read_case(ROOT / "cases" / f"paper_{fam}.toml")
        if scale > 1:
            case = dataclasses.replace(case, specimen=dataclasses.replace(
                case.specimen, width=scale * case.specimen.width,
                height=scale * case.specimen.height))
        meso, _ = generate_mesostructure(case)
        h = case.spacing()
        lat, t_grid = best_time(lambda m=meso, h=h: grid_tessellation(m, h),
                                3 if scale == 1 else 1)
        _, t_classic = best_time(lambda m=meso: classic_tessellation(m), 3)
        label = f"{fam} {case.specimen.width:.0f} x {case.specimen.height:.0f}"
        ratio = ""
        if scale == 1:
            base[fam] = t_grid
        else:
            ratio = f" (= {t_grid / base[fam]:.1f} x)"
        print(f"| {label} | {h:g} | {lat.info['n_points']:,} | {lat.n_facets} | "
              f"{t_grid:.2f}{ratio} | {t_classic:.3f} |")


def speed_accuracy(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spacings = [1.6, 1.2, 0.8, 0.6, 0.4, 0.3, 0.2, 0.1]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    print("\n| family | spacing (mm) | time (s) | containment min | facet length err | "
          "cell area err |")
    print("|---|---|---|---|---|---|")
    for fam, marker in (("circles", "o"), ("ellipses_3", "s"), ("rectangles_3", "^")):
        case = read_case(ROOT / "cases" / f"paper_{fam}.toml")
        meso, _ = generate_mesostructure(case)
        rows = []
        for h in spacings:
            try:
                lat, dt = best_time(lambda m=meso, h=h: grid_tessellation(m, h), 1)
            except Exception as exc:  # a spacing too coarse for the smallest particles
                print(f"| {fam} | {h} | – | {exc} | | |")
                continue
            rows.append((h, dt, containment(lat, meso).min(), lat.facet_length().sum(),
                         lat.cell_area))
        ref = rows[-1]
        t = np.array([r[1] for r in rows[:-1]])
        cont = np.array([r[2] for r in rows[:-1]])
        e_len = np.array([abs(r[3] - ref[3]) / ref[3] for r in rows[:-1]])
        e_area = np.array([np.abs(r[4] - ref[4]).sum() / ref[4].sum() for r in rows[:-1]])
        for r, el, ea in zip(rows[:-1], e_len, e_area):
            print(f"| {fam} | {r[0]} | {r[1]:.2f} | {r[2]:.3f} | {el:.2e} | {ea:.2e} |")
        axes[0].plot(t, cont, marker=marker, label=fam)
        axes[1].loglog(t, e_len, marker=marker, label=f"{fam}: total facet length")
        axes[1].loglog(t, e_area, marker=marker, ls="--", label=f"{fam}: cell areas")
    axes[0].axhline(0.995, color="k", lw=0.6, ls=":")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("wall time (s)")
    axes[0].set_ylabel("containment, worst aggregate")
    axes[1].set_xlabel("wall time (s)")
    axes[1].set_ylabel("relative error vs h = 0.1 mm")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle("Grid tessellation: spacing 1.6 ... 0.2 mm, paper specimens")
    fig.tight_layout()
    fig.savefig(path, dpi=150)


if __name__ == "__main__":
    timing_table()
    speed_accuracy(ROOT / "docs" / "tessellation_speed_accuracy.png")
