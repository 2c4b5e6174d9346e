"""The power study's measures against IMPL-EX's step (docs/results.md, "The step spread"):
the first seeds of the power study's six families at its settings, and again with the step
control divided by K (the targets and the longest step over K, as tests/test_schemes.py and
benchmarks/bench_final_drop.py divide it), each set a study of its own folder.

For every measure, as the power study's rounding spread has it: the largest shift of a
family mean against the half-width of that mean's 95 % interval over the same seeds (a
measure the step moves by more than that cannot be decided on at this step). For the
comparisons of findings (ii) and (iii): the relative difference of the family means at the
default step and at K, with their 95 % bootstrap intervals (the power study's ``interval``).
Both sets use the same seeds and code, so what differs between them is the step alone.

Run (resumable: a rerun skips the specimens done):
    .venv/bin/python cases/step_spread.py out/step_spread [--divide 4] [--seeds 10]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "cases"))

from power_report import run_commits  # noqa: E402
from power_study import (  # noqa: E402
    ALIKE,
    ELONGATION,
    ENERGY,
    MILDNESS,
    STUDY,
    _study_file,
    commit,
    interval,
    mean_shifts,
    pct,
    specimens,
    step_overrides,
    values,
)

from ldpm_implicit.errors import CaseError  # noqa: E402
from ldpm_implicit.studies import read_study, study  # noqa: E402
from ldpm_implicit.tomltable import load_toml  # noqa: E402


def step_study_file(out: Path, k: float, seeds: list[int]) -> Path:
    """The study file of the power study's families at ``seeds`` with the step control over
    ``k`` (1: its own settings), in out/K<k>."""
    folder = out / f"K{k:g}"
    folder.mkdir(parents=True, exist_ok=True)
    return _study_file(folder, step_overrides(load_toml(STUDY), k), seeds, f"K{k:g}")


def run_set(out: Path, k: float, seeds: list[int]) -> tuple[dict, float, list[dict]]:
    """``step_study_file``'s study: its runs (power_study.specimens), its wall time and its
    folder's runs.jsonl (each invocation that ran specimens: how many, on which commit)."""
    path = step_study_file(out, k, seeds)
    folder = path.parents[1]
    t0 = time.perf_counter()
    res = study(path, folder, progress=True)
    log = folder / "runs.jsonl"
    if res.ran:
        with log.open("a") as fh:
            fh.write(json.dumps({"ran": res.ran, "commit": commit()}) + "\n")
    record = ([json.loads(ln) for ln in log.read_text().splitlines() if ln]
              if log.exists() else [])
    return (specimens(folder, read_study(STUDY).families, seeds), time.perf_counter() - t0,
            record)


def differences(default: dict, divided: dict) -> list[dict]:
    """Findings (ii) and (iii)'s comparisons at both steps: the relative difference of the
    family means and its 95 % interval."""
    rows = []
    for finding, key, pairs in (("ii", ENERGY, ELONGATION), ("ii", MILDNESS, ELONGATION),
                                ("iii", ENERGY, ALIKE)):
        for a, b in pairs:
            row = {"finding": finding, "measure": key, "first": a, "second": b}
            for name, runs in (("default", default), ("divided", divided)):
                va, vb = values(runs, a, key), values(runs, b, key)
                est, lo, hi = (interval(va, vb, 0.95) if va.size and vb.size
                               else (np.nan, np.nan, np.nan))
                row[name] = {"difference": est, "interval_95": [lo, hi]}
            rows.append(row)
    return rows


def specimen_time(runs: dict) -> float:
    """The specimens' own wall times summed (s): a set's cost, however many invocations
    its study took."""
    return float(sum(r.get("wall_time_s") or 0.0 for v in runs.values() for r in v))


def family_means(default: dict, divided: dict, k: float) -> list[str]:
    """Finding (ii)'s two measures, each family's mean and count at both steps: a
    Markdown table's lines."""
    lines = [f"| family | {ENERGY}, default | step / {k:g} | {MILDNESS}, default | "
             f"step / {k:g} |", "|---|---|---|---|---|"]
    for fam in default:
        cells = []
        for key, fmt in ((ENERGY, ".1f"), (MILDNESS, ".3f")):
            for runs in (default, divided):
                v = values(runs, fam, key)
                cells.append(f"{v.mean():{fmt}} ({v.size})" if v.size else "–")
        lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    return lines


def report(k: float, n: int, spread_: dict, rows: list[dict], times: dict,
           means: list[str], commits: str) -> str:
    """The three Markdown tables; ``commits``: the code the specimens ran on."""
    lines = [f"Seeds 1–{n} of each family at the power study's settings and with the step "
             f"control / {k:g}; the specimens' own wall times sum to {times[1]:.0f} s and "
             f"{times[k]:.0f} s; run on {commits}.", "",
             f"| measure | worst family | its mean, default | its mean, step / {k:g} | "
             "95 % half-width (default) | shift / half-width | decided on |",
             "|---|---|---|---|---|---|---|"]
    for key, s in spread_.items():
        lines.append(f"| {key} | {s['worst_family']} | {s['mean_reference']:.4g} | "
                     f"{s['mean_other']:.4g} | {s['half_width_95']:.4g} | "
                     f"{s['shift_over_half_width']:.2f} | "
                     f"{'yes' if s['stable'] else 'no: the step moves it'} |")
    lines += ["", f"| finding | measure | second vs first | default: difference (95 %) | "
                  f"step / {k:g}: difference (95 %) |", "|---|---|---|---|---|"]
    for r in rows:
        cells = []
        for name in ("default", "divided"):
            d = r[name]
            lo, hi = d["interval_95"]
            cells.append(f"{pct(d['difference'])} ({pct(lo)} … {pct(hi)})")
        lines.append(f"| ({r['finding']}) | {r['measure']} | {r['second']} vs {r['first']} | "
                     f"{cells[0]} | {cells[1]} |")
    return "\n".join(lines + [""] + means)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--divide", type=float, default=4.0, help="K > 1 (default 4)")
    p.add_argument("--seeds", type=int, default=10, help="seeds 1..N a family, N >= 3")
    args = p.parse_args()
    try:
        if not args.divide > 1:
            raise CaseError(f"--divide = {args.divide:g}: must be > 1")
        if args.seeds < 3:
            raise CaseError(f"--seeds = {args.seeds}: must be >= 3 (the intervals need 3)")
    except CaseError as err:
        sys.exit(f"step_spread: {err}")
    commit()
    seeds = list(range(1, args.seeds + 1))
    runs, walls, record = {}, {}, []
    try:
        for k in (1.0, args.divide):
            runs[k], walls[k], ran = run_set(args.out, k, seeds)
            record += ran
    except KeyboardInterrupt:
        print("step_spread: interrupted; the same command resumes it", file=sys.stderr)
        sys.exit(4)
    families = read_study(STUDY).families
    spread_ = mean_shifts(runs[1.0], runs[args.divide], families)
    rows = differences(runs[1.0], runs[args.divide])
    times = {k: specimen_time(r) for k, r in runs.items()}
    # the runs' code, not this invocation's: a resumed one that ran nothing adds none
    commits = run_commits(record)
    (args.out / f"step_spread_K{args.divide:g}.json").write_text(json.dumps(
        {"commit": commits, "report_commit": commit(), "divide": args.divide, "seeds": seeds,
         "study_wall_s": {f"K{k:g}": w for k, w in walls.items()},
         "specimen_time_s": {f"K{k:g}": t for k, t in times.items()},
         "spread": spread_, "comparisons": rows,
         "specimens": {f"K{k:g}": {f: len(v) for f, v in r.items()} for k, r in runs.items()}},
        indent=1) + "\n")
    means = family_means(runs[1.0], runs[args.divide], args.divide)
    print(report(args.divide, args.seeds, spread_, rows, times, means, commits))


if __name__ == "__main__":
    main()
