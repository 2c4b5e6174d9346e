"""Particles only where the beam cracks (issue 32): notched beams at Hoover's proportions
(cases/size_effect.py's ``beam``: span 2.176 D, length 2.4 D, a0 = 0.3 D, bearings 0.1 D,
4-10 mm aggregates) with the validation's calibrated facets (docs/validation.md: sigma_t
4.34 MPa, l_t 263.9 mm), each run end to end (generation, tessellation, the load path) in its
own process (its memory is its own), in three models:

- ``full``: particles everywhere (``[model] adaptive = false``);
- ``adaptive``: particles in the zone of ``[model] threshold`` only, generated there, an
  elastic continuum elsewhere (the time a user pays);
- ``paired``: the same zone with the whole specimen's aggregates in it
  (``zone_aggregates = "whole"``: the full run's own aggregates there, so that its error is
  the continuum's and not another mesostructure's).

Prints one JSON line a run (peak load, work of fracture, steps, wall time, DOFs, cells,
peak memory), then the tables of docs/adaptive.md: each model's mean over the seeds against
the full lattice's, and writes docs/figures/adaptive_error_time.png (error against time) and
adaptive_curves.png (P-CMOD of the largest depth) with ``--figures``.

Run: .venv/bin/python benchmarks/bench_adaptive.py OUT [--depths 93,215,500] [--seeds 1,2,3]
[--thresholds 0.3,0.5,0.7] [--figures]; rows already in OUT/rows.jsonl are not rerun.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CALIBRATED = {"sigma_t": 4.34, "l_t": 263.9}     # docs/validation.md's calibration
AGGREGATES = {"d_min": 4.0, "d_max": 10.0, "fraction": 0.36, "grading": "fuller",
              "fuller_exponent": 0.5, "enlargement": {"absolute": 1.0}}


def beam_case(depth: float, seed: int, model: str, threshold: float):
    from ldpm_implicit import Case

    spec = importlib_beam()(depth, AGGREGATES, seed)
    spec["material"] = dict(CALIBRATED)
    if model != "full":
        spec["model"] = {"adaptive": True, "threshold": threshold,
                         "zone_aggregates": "whole" if model == "paired" else "own"}
    return Case.from_dict(spec, name=spec["name"])


def importlib_beam():
    import importlib.util

    spec = importlib.util.spec_from_file_location("size_effect",
                                                  ROOT / "cases" / "size_effect.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.beam


def one(out: Path, depth: float, seed: int, model: str, threshold: float) -> dict:
    """One run in this process, end to end: its JSON record."""
    from ldpm_implicit import api

    case = beam_case(depth, seed, model, threshold)
    folder = out / (f"D{depth:g}_s{seed}_{model}"
                    + ("" if model == "full" else f"_{threshold:g}"))
    t0 = time.perf_counter()
    summary = api.run(case, folder, overwrite=True, allow_large=True).summary
    wall = time.perf_counter() - t0
    zone = summary.get("zone", {})
    return {"depth": depth, "seed": seed, "model": model,
            "threshold": None if model == "full" else threshold, "folder": str(folder),
            "status": summary["status"], "wall_s": wall, "peak_load": summary.get("peak_load"),
            "work_of_fracture": summary.get("work_of_fracture"),
            "traced": summary.get("work_of_fracture_traced"), "steps": summary.get("steps"),
            "n_dofs": summary.get("n_dofs"), "cells": summary["tessellation"]["n_cells"],
            "continuum_elements": zone.get("continuum_elements", 0),
            "zone_share": zone.get("share_of_specimen", 1.0),
            "continuum_max_over_sigma_t": zone.get("continuum_max_over_sigma_t"),
            "max_out_of_balance": summary.get("max_out_of_balance"),
            "energy_residual": summary.get("energy_residual"),
            "max_rss_GB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}


def key(r: dict) -> tuple:
    return (r["depth"], r["seed"], r["model"], r["threshold"])


def tables(rows: list[dict]) -> str:
    """docs/adaptive.md's table: per depth and model, the means over the seeds and their
    errors against the full lattice's mean (and the paired errors seed by seed)."""
    import numpy as np

    lines = ["| D (mm) | model | threshold | seeds | peak (N/mm) | error | work of fracture "
             "(N/mm) | error | traced | wall (s) | x full | cells | DOFs | memory (GB) | "
             "continuum s1 / sigma_t |", "|" + "---|" * 15]
    for depth in sorted({r["depth"] for r in rows}):
        at = [r for r in rows if r["depth"] == depth and r["status"] == "finished"]
        full = [r for r in at if r["model"] == "full"]
        if not full:
            continue
        fp = np.mean([r["peak_load"] for r in full])
        fw = np.mean([r["work_of_fracture"] for r in full])
        ft = np.mean([r["wall_s"] for r in full])
        groups = sorted({(r["model"], r["threshold"]) for r in at},
                        key=lambda g: (g[0] != "full", g[0], g[1] or 0))
        for model, th in groups:
            g = [r for r in at if r["model"] == model and r["threshold"] == th]
            p = np.mean([r["peak_load"] for r in g])
            w = np.mean([r["work_of_fracture"] for r in g])
            t = np.mean([r["wall_s"] for r in g])
            s1 = [r["continuum_max_over_sigma_t"] for r in g
                  if r["continuum_max_over_sigma_t"] is not None]
            lines.append(
                f"| {depth:g} | {model} | {th if th is not None else '–'} | {len(g)} | "
                f"{p:.2f} | {p / fp - 1:+.1%} | {w:.4f} | {w / fw - 1:+.1%} | "
                f"{sum(bool(r['traced']) for r in g)}/{len(g)} | {t:.1f} | {t / ft:.3f} | "
                f"{np.mean([r['cells'] for r in g]):.0f} | "
                f"{np.mean([r['n_dofs'] for r in g]):.0f} | "
                f"{max(r['max_rss_GB'] for r in g):.2f} | "
                f"{max(s1):.2f} |" if s1 else
                f"| {depth:g} | {model} | – | {len(g)} | {p:.2f} | – | {w:.4f} | – | "
                f"{sum(bool(r['traced']) for r in g)}/{len(g)} | {t:.1f} | 1 | "
                f"{np.mean([r['cells'] for r in g]):.0f} | "
                f"{np.mean([r['n_dofs'] for r in g]):.0f} | "
                f"{max(r['max_rss_GB'] for r in g):.2f} | – |")
    return "\n".join(lines)


def figures(rows: list[dict], docs: Path) -> None:
    """Error of the peak and of the work of fracture against the wall time over the full
    lattice's (means over the seeds), and the P-CMOD curves of the largest depth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    marks = {"adaptive": "o", "paired": "s"}
    for depth in sorted({r["depth"] for r in rows}):
        at = [r for r in rows if r["depth"] == depth and r["status"] == "finished"]
        full = [r for r in at if r["model"] == "full"]
        if not full:
            continue
        fp = np.mean([r["peak_load"] for r in full])
        fw = np.mean([r["work_of_fracture"] for r in full])
        ft = np.mean([r["wall_s"] for r in full])
        for model, m in marks.items():
            for th in sorted({r["threshold"] for r in at if r["model"] == model}):
                g = [r for r in at if r["model"] == model and r["threshold"] == th]
                t = np.mean([r["wall_s"] for r in g]) / ft
                for ax, name, ref in ((axes[0], "peak_load", fp),
                                      (axes[1], "work_of_fracture", fw)):
                    err = abs(np.mean([r[name] for r in g]) / ref - 1)
                    ax.plot(t, 100 * err, m, ms=6, label=f"D {depth:g} {model} {th:g}")
    for ax, title in zip(axes, ("peak load", "work of fracture")):
        ax.set_xscale("log")
        ax.set_xlabel("wall time / the full lattice's")
        ax.set_ylabel(f"|error| of the {title} (%)")
        ax.grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=5, ncol=2)
    fig.tight_layout()
    fig.savefig(docs / "adaptive_error_time.png", dpi=150)
    plt.close(fig)
    depth = max(r["depth"] for r in rows)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for r in rows:
        if r["depth"] != depth or r["seed"] != 1 or r["status"] != "finished":
            continue
        data = np.genfromtxt(Path(r["folder"]) / "curve.csv", delimiter=",", names=True,
                             dtype=None, encoding=None)
        label = r["model"] + ("" if r["threshold"] is None else f" {r['threshold']:g}")
        ax.plot(data["cmod"], data["load"], lw=1.2 if r["model"] == "full" else 0.8,
                label=label)
    ax.set_xlabel("CMOD (mm)")
    ax.set_ylabel("load P (N/mm)")
    ax.set_title(f"D = {depth:g} mm, seed 1", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(docs / "adaptive_curves.png", dpi=150)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--depths", default="93,215,500")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--thresholds", default="0.3,0.5,0.7")
    ap.add_argument("--models", default="full,adaptive,paired")
    ap.add_argument("--figures", action="store_true")
    ap.add_argument("--one", nargs=4, metavar=("DEPTH", "SEED", "MODEL", "THRESHOLD"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.one:
        d, s, m, t = a.one
        print(json.dumps(one(a.out, float(d), int(s), m, float(t))), flush=True)
        return
    store = a.out / "rows.jsonl"
    rows = [json.loads(x) for x in store.read_text().splitlines()] if store.exists() else []
    done = {key(r) for r in rows}
    for depth in (float(x) for x in a.depths.split(",")):
        for seed in (int(x) for x in a.seeds.split(",")):
            for model in a.models.split(","):
                for th in ([None] if model == "full" else
                           [float(x) for x in a.thresholds.split(",")]):
                    if (depth, seed, model, th) in done:
                        continue
                    res = subprocess.run([sys.executable, __file__, str(a.out), "--one",
                                          str(depth), str(seed), model, str(th or 0.5)],
                                         capture_output=True, text=True)
                    if res.returncode != 0:
                        print(f"D {depth:g} seed {seed} {model} {th}: failed\n"
                              f"{res.stderr[-2000:]}", file=sys.stderr)
                        continue
                    row = json.loads(res.stdout.strip().splitlines()[-1])
                    print(json.dumps(row), flush=True)
                    rows.append(row)
                    with open(store, "a") as fh:
                        fh.write(json.dumps(row) + "\n")
    print(tables(rows))
    if a.figures:
        figures(rows, ROOT / "docs" / "figures")


if __name__ == "__main__":
    main()
