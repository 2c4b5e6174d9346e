"""Particles only where the beam cracks (issue 32): notched beams at Hoover's proportions
(cases/size_effect.py's ``beam``: span 2.176 D, length 2.4 D, a0 = 0.3 D, bearings 0.1 D,
4-10 mm aggregates) with the validation's calibrated facets (docs/validation.md: sigma_t
4.34 MPa, l_t 263.9 mm), each run end to end (generation, tessellation, the load path) in its
own process (its memory is its own), in five models:

- ``full``: particles everywhere (``[model] adaptive = false``);
- ``adaptive``: particles in the a-priori zone of ``[model] threshold`` only (``grow =
  false``), generated there, an elastic continuum elsewhere;
- ``paired``: the same zone with the whole specimen's aggregates in it
  (``zone_aggregates = "whole"``: the full run's own aggregates there, so that its error is
  the continuum's and not another mesostructure's);
- ``grown``: the paired zone, grown during the run where the continuum's stress measure
  reaches threshold x sigma_t (``grow = true``, the default: what a user runs);
- ``grown_min``: the same from the smallest zone (``initial_threshold = 1``: the notch's
  strip), all the rest of it grown.

Prints one JSON line a run (peak load, work of fracture, steps, wall time, DOFs, cells,
peak memory), then the tables of docs/adaptive.md: each model's mean over the seeds against
the full lattice's, and writes docs/figures/adaptive_error_time.png (error against time) and
adaptive_curves.png (P-CMOD of the largest depth) with ``--figures``.

Run: .venv/bin/python benchmarks/bench_adaptive.py OUT [--depths 93,215,500] [--seeds 1,2,3]
[--thresholds 0.3,0.5,0.7] [--models full,adaptive,paired] [--reuse ROWS] [--figures];
rows already in OUT/rows.jsonl are not rerun; ``--reuse``: a rows.jsonl whose rows of the
models not asked for join the tables (the full runs of an earlier commit, where the code of
``adaptive = false`` did not change: make run byte for byte).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CALIBRATED = {"sigma_t": 4.34, "l_t": 263.9}     # docs/validation.md's calibration
CAP_S = 1200.0    # a run's wall-time cap (s): a run stalled on a plateau stops, incomplete
AGGREGATES = {"d_min": 4.0, "d_max": 10.0, "fraction": 0.36, "grading": "fuller",
              "fuller_exponent": 0.5, "enlargement": {"absolute": 1.0}}


def beam_case(depth: float, seed: int, model: str, threshold: float):
    from ldpm_implicit import Case

    spec = importlib_beam()(depth, AGGREGATES, seed)
    spec["material"] = dict(CALIBRATED)
    spec["solver"] = {"max_wall_time": CAP_S}
    if model != "full":
        spec["model"] = {"adaptive": True, "threshold": threshold,
                         "zone_aggregates": "own" if model == "adaptive" else "whole",
                         "grow": model.startswith("grown")}
        if model == "grown_min":
            spec["model"]["initial_threshold"] = 1.0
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
            "n_dofs": summary.get("n_dofs"),
            "cells": summary.get("n_particles", summary["tessellation"]["n_cells"]),
            "continuum_elements": zone.get("continuum_elements", 0),
            "zone_share": zone.get("final_share_of_specimen",
                                   zone.get("share_of_specimen", 1.0)),
            "first_zone_share": zone.get("share_of_specimen", 1.0),
            "grew": zone.get("grew", 0), "final_cells": zone.get("final_n_cells"),
            "continuum_max_over_sigma_t": zone.get("continuum_max_over_sigma_t"),
            "max_out_of_balance": summary.get("max_out_of_balance"),
            "energy_residual": summary.get("energy_residual"),
            "max_rss_GB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}


def key(r: dict) -> tuple:
    return (r["depth"], r["seed"], r["model"], r["threshold"])


JUMP = 0.1     # a step that drops the load by more than this x the peak: the trace ends


def traced_extent(curve) -> float:
    """The CMOD (mm) up to which a run's P-CMOD curve is followed: the row before the first
    step that drops the load by more than JUMP x its peak."""
    load, cmod = curve["load"], curve["cmod"]
    peak = load.max()
    drops = np.flatnonzero(load[:-1] - load[1:] > JUMP * peak)
    end = drops[0] if drops.size else len(load) - 1
    return float(np.max(cmod[:end + 1]))


def work_to(curve, cmod_c: float) -> float:
    """External work (N mm per mm) when the CMOD first reaches cmod_c (interpolated)."""
    cmod, work = curve["cmod"], curve["external_work"]
    k = int(np.argmax(cmod >= cmod_c)) if np.any(cmod >= cmod_c) else len(cmod) - 1
    if k == 0:
        return float(work[0])
    t = (cmod_c - cmod[k - 1]) / max(cmod[k] - cmod[k - 1], 1e-300)
    return float(work[k - 1] + min(max(t, 0.0), 1.0) * (work[k] - work[k - 1]))


def read(r: dict):
    return np.genfromtxt(Path(r["folder"]) / "curve.csv", delimiter=",", names=True,
                         dtype=None, encoding=None)


def usable(r: dict) -> bool:
    """A run whose curve passed its peak (below 0.9 x it after it): its peak and its traced
    work are measured, also when its control failed later on the softening branch (a
    failure is counted in the table's seeds column)."""
    if not (Path(r["folder"]) / "curve.csv").exists():
        return False
    load = read(r)["load"]
    k = int(np.argmax(load))
    return bool(k < len(load) - 1 and load[k + 1:].min() < 0.9 * load[k])


def compare(rows: list[dict], depth: float):
    """The full runs of ``depth`` by seed, and per (model, threshold) the errors seed by seed
    against the full run of the same seed, over the seeds where both finished: the peak,
    and the work to the common CMOD (the smaller of the two runs' traced extents: a run
    whose control jumped from the softening branch to the unloaded one has no tail to
    compare); the wall time (summed over those seeds, against the full runs')."""
    full = {r["seed"]: r for r in rows if r["depth"] == depth and r["model"] == "full"
            and usable(r)}
    out = []
    for model, th in sorted({(r["model"], r["threshold"]) for r in rows
                             if r["depth"] == depth and r["model"] != "full"}):
        g = [r for r in rows if r["depth"] == depth and r["model"] == model
             and r["threshold"] == th]
        ok = [r for r in g if usable(r) and r["seed"] in full]
        stats = {"model": model, "threshold": th, "runs": len(g), "ok": ok,
                 "finished": sum(r["status"] == "finished" for r in g), "peak": [],
                 "work": [], "cmod": []}
        for r in ok:
            f = full[r["seed"]]
            cf, cr = read(f), read(r)
            c = min(traced_extent(cf), traced_extent(cr))
            stats["peak"].append(r["peak_load"] / f["peak_load"] - 1)
            stats["work"].append(work_to(cr, c) / work_to(cf, c) - 1)
            stats["cmod"].append(c)
        if ok:
            stats["wall"] = (np.sum([r["wall_s"] for r in ok])
                             / np.sum([full[r["seed"]]["wall_s"] for r in ok]))
        out.append(stats)
    return full, out


def tables(rows: list[dict]) -> str:
    """docs/adaptive.md's table (``compare``'s numbers per depth, model and threshold: the
    mean error and its range over the seeds; cells, DOFs, memory and the continuum's
    largest averaged stress)."""
    lines = ["| D (mm) | model | threshold | seeds (compared / finished / run) | peak: mean error "
             "(range) | work to the common CMOD: mean error (range) | common CMOD (mm) | "
             "wall time / full's | cells / full's | DOFs | memory (GB) | continuum s1 / "
             "sigma_t (max) | growths (mean; zone's share first → last) |", "|" + "---|" * 13]
    for depth in sorted({r["depth"] for r in rows}):
        full, groups = compare(rows, depth)
        if not full:
            continue
        fr = list(full.values())
        runs = [r for r in rows if r["depth"] == depth and r["model"] == "full"]
        done = sum(r["status"] == "finished" for r in runs)
        lines.append(f"| {depth:g} | full | – | {len(fr)} / {done} / {len(runs)} | "
                     f"{np.mean([r['peak_load'] for r in fr]):.1f} N/mm | – | – | "
                     f"{np.mean([r['wall_s'] for r in fr]):.1f} s | "
                     f"{np.mean([r['cells'] for r in fr]):.0f} cells | "
                     f"{np.mean([r['n_dofs'] for r in fr]):.0f} | "
                     f"{max(r['max_rss_GB'] for r in fr):.2f} | – | – |")
        for g in groups:
            ok, pe, we = g["ok"], g["peak"], g["work"]
            head = (f"| {depth:g} | {g['model']} | {g['threshold']:g} | {len(ok)} / "
                    f"{g['finished']} / {g['runs']} |")
            if not ok:
                lines.append(head + " |" * 9)
                continue
            cells = np.mean([r["cells"] / full[r["seed"]]["cells"] for r in ok])
            s1 = max(r["continuum_max_over_sigma_t"] or 0 for r in ok)
            lines.append(
                f"{head} {np.mean(pe):+.1%} ({min(pe):+.1%} … {max(pe):+.1%}) | "
                f"{np.mean(we):+.1%} ({min(we):+.1%} … {max(we):+.1%}) | "
                f"{min(g['cmod']):.3f}–{max(g['cmod']):.3f} | {g['wall']:.3f} | "
                f"{cells:.2f} | {np.mean([r['n_dofs'] for r in ok]):.0f} | "
                f"{max(r['max_rss_GB'] for r in ok):.2f} | {s1:.2f} | {_growths(ok)} |")
    return "\n".join(lines)


def _growths(ok: list[dict]) -> str:
    if not ok[0]["model"].startswith("grown"):
        return "– (a priori)"
    first = np.mean([r.get("first_zone_share", r["zone_share"]) for r in ok])
    last = np.mean([r["zone_share"] for r in ok])
    return f"{np.mean([r.get('grew', 0) for r in ok]):.1f}; {first:.2f} → {last:.2f}"


def figures(rows: list[dict], docs: Path) -> None:
    """|mean error| of the peak and of the work to the common CMOD against the wall time
    over the full lattice's (``compare``), and the P-CMOD curves of the largest depth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    marks = {"adaptive": "o", "paired": "s", "grown": "^", "grown_min": "v"}
    colours = {93.0: "C0", 215.0: "C1", 500.0: "C2"}
    for depth in sorted({r["depth"] for r in rows}):
        _, groups = compare(rows, depth)
        for g in groups:
            if not g["ok"]:
                continue
            for ax, name in ((axes[0], "peak"), (axes[1], "work")):
                ax.plot(g["wall"], 100 * abs(np.mean(g[name])), marks[g["model"]],
                        color=colours.get(depth, "k"), ms=4 + 4 * g["threshold"],
                        label=f"D {depth:g} {g['model']} {g['threshold']:g}")
    for ax, title in zip(axes, ("peak load", "work to the common CMOD")):
        ax.set_xscale("log")
        ax.set_xlabel("wall time / the full lattice's")
        ax.set_ylabel(f"|mean error| of the {title} (%)")
        ax.grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=5, ncol=2)
    fig.tight_layout()
    fig.savefig(docs / "adaptive_error_time.png", dpi=150)
    plt.close(fig)
    depth = max(r["depth"] for r in rows)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for r in rows:
        if r["depth"] != depth or r["seed"] != 1 or not usable(r):
            continue
        data = read(r)
        label = r["model"] + ("" if r["threshold"] is None else f" {r['threshold']:g}")
        ax.plot(data["cmod"], data["load"], lw=1.4 if r["model"] == "full" else 0.8,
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
    ap.add_argument("--reuse", type=Path)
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
    if a.reuse is not None:
        asked = set(a.models.split(","))
        for line in a.reuse.read_text().splitlines():
            r = json.loads(line)
            if r["model"] not in asked and key(r) not in done:
                rows.append(r)
                done.add(key(r))
                with open(store, "a") as fh:
                    fh.write(line + "\n")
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
