"""The power study (docs/results.md, "Deciding the findings"): the paper's six families in
rounds of 5 seeds a family until every finding is decided or 40 a family, then bootstrap
intervals of the family differences, the rounding spread of each measure, the figures, and the
section of docs/results.md.

The rule, fixed before the runs: after each round of 5 seeds (looks at n = 5, 10, ..., 40),
each comparison of a finding gets a bootstrap interval (BCa, scipy.stats.bootstrap) of the
relative difference of the family means at the level 1 - 0.05/8 (Bonferroni over the 8 looks,
so that stopping on a look keeps the error of a verdict at 5 %). A comparison of findings (i)
and (ii) is decided when its interval excludes zero; of finding (iii) ("alike") when it lies
within +-EQUIVALENCE of zero, or wholly outside that band. The study stops after the round in
which every comparison is decided, or at 40. The verdicts are those of the last look's
intervals at that level; the 95 % intervals are shown beside them.

Machine independence: ROUNDING_SEEDS of every family run a second time with IMPL-EX's error
target multiplied by 1 + 1e-12 (a rounding-level change, as benchmarks/bench_rounding_spread.py);
a measure is decided on only if each family's mean moves by less than the half-width of the
95 % interval of that mean over the same seeds.

Run (resumable: a rerun continues the rounds from the specimens done; ``--divide K``: IMPL-EX's
step control over K, the rule's test at a finer step, into a folder of its own):
    .venv/bin/python cases/power_study.py out/power [--docs] [--scheduler tcp://HOST:PORT]
    [--divide K]
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.io.curves import read_curve  # noqa: E402
from ldpm_implicit.io.post_peak import post_peak_measures  # noqa: E402
from ldpm_implicit.studies import dump_toml, read_study, study  # noqa: E402
from ldpm_implicit.tomltable import load_toml  # noqa: E402

STUDY = ROOT / "cases" / "paper_compression_power.toml"
ROUND, ALPHA, EQUIVALENCE = 5, 0.05, 0.10
ROUNDING_SEEDS = tuple(range(1, 11))
PERTURBATION = 1e-12
ELONGATION = (("circles", "ellipses_2"), ("circles", "ellipses_3"),
              ("squares", "rectangles_2"), ("squares", "rectangles_3"))
ALIKE = (("ellipses_2", "rectangles_2"), ("ellipses_3", "rectangles_3"))
# the measures of finding (ii), chosen on round 1 (seeds 1-5) by their coefficient of
# variation before any later seed ran (docs/results.md, "Which measures")
ENERGY, MILDNESS = "dissipated_to_lateral_3", "envelope_mean_to_1.5"
CANDIDATES = ("post_peak_energy", "softening_modulus_lateral", "dissipated_to_20pct",
              "dissipated_to_lateral_3", "envelope_at_1.5", "envelope_at_2",
              "envelope_mean_to_1.5", "envelope_mean_to_2")
# (finding, measure, pairs, the paper's direction of the second family against the first)
FINDINGS = (("i", "peak_stress", ELONGATION, "lower"),
            ("ii", ENERGY, ELONGATION, "higher"),
            ("ii", MILDNESS, ELONGATION, "higher"),
            ("iii", "peak_stress", ALIKE, "alike"),
            ("iii", ENERGY, ALIKE, "alike"))


def step_overrides(base: dict, k: float) -> dict:
    """The study file's data with IMPL-EX's step control divided by ``k`` (its targets and
    longest step over k, as tests/test_schemes.py halves them; 1: unchanged)."""
    if k != 1:
        from ldpm_implicit.solvers.implex_settings import Settings

        ix = Settings()
        over = base.setdefault("overrides", {}).setdefault("solver", {})
        over.setdefault("implex", {}).update(
            target=ix.target / k, softening_target=ix.softening_target / k,
            max_growth=ix.max_growth / k)
    return base


def specimens(out: Path, families, seeds) -> dict[str, list[dict]]:
    """Each finished specimen's summary values and post-peak measures, by family."""
    runs: dict[str, list[dict]] = {}
    for fam in families:
        for seed in seeds:
            d = out / fam / f"seed_{seed}"
            try:
                s = json.loads((d / "summary.json").read_text())
            except (OSError, ValueError):
                continue
            if s.get("status") != "finished":
                continue
            c = read_curve(d / "curve.csv")
            runs.setdefault(fam, []).append({
                "seed": seed, "peak_stress": s["peak_stress"],
                "post_peak_energy": s.get("post_peak_energy"),
                "softening_modulus_lateral": s.get("softening_modulus_lateral"),
                "wall_time_s": s.get("wall_time_s"), **post_peak_measures(c)})
    return runs


def pct(x: float) -> str:
    """A relative difference as a signed percentage ("–" where it is not finite)."""
    return "–" if not np.isfinite(x) else f"{100 * x:+.1f} %"


def values(runs, fam: str, key: str) -> np.ndarray:
    v = np.array([r.get(key) for r in runs.get(fam, [])], dtype=float)
    return v[np.isfinite(v)]


def interval(a: np.ndarray, b: np.ndarray, level: float) -> tuple[float, float, float]:
    """The relative difference mean(b)/mean(a) - 1 and its bootstrap interval at ``level``."""
    from scipy.stats import bootstrap

    def rel(x, y, axis=-1):
        return np.mean(y, axis=axis) / np.mean(x, axis=axis) - 1.0

    est = float(rel(a, b))
    if min(a.size, b.size) < 3:
        return est, np.nan, np.nan
    res = bootstrap((a, b), rel, n_resamples=9999, confidence_level=level, vectorized=True,
                    method="BCa", random_state=np.random.default_rng(0))
    lo, hi = res.confidence_interval
    if not (np.isfinite(lo) and np.isfinite(hi)):      # BCa degenerate: the percentile one
        res = bootstrap((a, b), rel, n_resamples=9999, confidence_level=level,
                        vectorized=True, method="percentile",
                        random_state=np.random.default_rng(0))
        lo, hi = res.confidence_interval
    return est, float(lo), float(hi)


def verdict(direction: str, lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "undecided"
    if direction == "alike":
        if -EQUIVALENCE <= lo and hi <= EQUIVALENCE:
            return "holds"
        return "does not hold" if lo > EQUIVALENCE or hi < -EQUIVALENCE else "undecided"
    if lo <= 0.0 <= hi:
        return "undecided"
    paper = (hi < 0.0) if direction == "lower" else (lo > 0.0)
    return "holds" if paper else "does not hold"


def comparisons(runs, looks: int) -> list[dict]:
    decide = 1.0 - ALPHA / looks
    rows = []
    for finding, key, pairs, direction in FINDINGS:
        for a, b in pairs:
            va, vb = values(runs, a, key), values(runs, b, key)
            est, lo, hi = interval(va, vb, decide)
            _, lo95, hi95 = interval(va, vb, 0.95)
            rows.append({"finding": finding, "measure": key, "first": a, "second": b,
                         "n": [int(va.size), int(vb.size)], "difference": est,
                         "interval": [lo, hi], "interval_95": [lo95, hi95],
                         "level": decide, "verdict": verdict(direction, lo, hi)})
    return rows


def run_rounds(out: Path, scheduler: str | None, divide: float = 1.0
               ) -> tuple[dict, list[dict], list[dict]]:
    """The rounds of the rule (the step control over ``divide``); returns the study's runs,
    the last look's comparisons and the rounds' record (seeds, specimens run, wall time)."""
    spec = read_study(STUDY)
    base = step_overrides(load_toml(STUDY), divide)
    looks = len(spec.seeds) // ROUND
    record, runs, rows = [], {}, []
    for k in range(1, looks + 1):
        seeds = list(spec.seeds[:k * ROUND])
        t0 = time.perf_counter()
        res = study(_study_file(out, base, seeds, f"round_{k}"), out, progress=True,
                    scheduler=scheduler)
        record.append({"round": k, "seeds": len(seeds), "ran": res.ran,
                       "wall_s": time.perf_counter() - t0, "failed": res.failed})
        with (out / "rounds.jsonl").open("a") as fh:      # every invocation's rounds kept
            fh.write(json.dumps({**record[-1], "commit": commit(), "divide": divide}) + "\n")
        runs = specimens(out, spec.families, seeds)
        rows = comparisons(runs, looks)
        open_ = [r for r in rows if r["verdict"] == "undecided"]
        print(f"power study: round {k} ({len(seeds)} seeds a family): "
              f"{len(rows) - len(open_)} of {len(rows)} comparisons decided", flush=True)
        if not open_:
            break
    return runs, rows, record


@functools.lru_cache(maxsize=1)
def commit() -> str:
    """The commit this invocation started on (its runs' code: Python keeps what it loaded)."""
    import subprocess

    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip() or "unknown"


def _study_file(out: Path, base: dict, seeds: list[int], name: str) -> Path:
    """A study file of ``seeds`` with the power study's families and overrides (the case
    files found where the power study's are)."""
    data = {**base, "name": f"{base.get('name', 'power')}_{name}", "seeds": seeds,
            "case_dir": str((STUDY.parent / base.get("case_dir", ".")).resolve())}
    path = out / "rounds" / f"{name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dump_toml(data) + "\n")
    return path


def rounding_spread(out: Path, scheduler: str | None, runs, divide: float = 1.0) -> dict:
    """ROUNDING_SEEDS again with the error target x (1 + PERTURBATION) (the step control
    over ``divide``, as the rounds have it): each measure's largest family-mean shift
    against the half-width of that mean's 95 % interval (``mean_shifts``)."""
    from ldpm_implicit.solvers.implex_settings import Settings

    base = step_overrides(load_toml(STUDY), divide)
    over = base.setdefault("overrides", {}).setdefault("solver", {})
    over.setdefault("implex", {})["target"] = (Settings().target / divide
                                               * (1 + PERTURBATION))
    folder = out / "rounding"
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = study(_study_file(folder, base, list(ROUNDING_SEEDS), "rounding"), folder,
                progress=True, scheduler=scheduler)
    with (out / "rounds.jsonl").open("a") as fh:
        fh.write(json.dumps({"round": "rounding", "seeds": len(ROUNDING_SEEDS),
                             "ran": res.ran, "wall_s": time.perf_counter() - t0,
                             "failed": res.failed, "commit": commit(),
                             "divide": divide}) + "\n")
    families = read_study(STUDY).families
    other = specimens(folder, families, ROUNDING_SEEDS)
    same = {f: [r for r in runs.get(f, []) if r["seed"] in ROUNDING_SEEDS] for f in families}
    return mean_shifts(same, other, families)


def mean_shifts(reference: dict, other: dict, families) -> dict:
    """Each measure's largest shift of a family mean from ``reference`` to ``other`` (runs
    of the same seeds) over the half-width of the reference mean's 95 % interval: the
    rounding spread's test, and step_spread's with the step in place of the rounding (a
    measure is ``stable`` under the change below 1; families with fewer than 3 values are
    left out, a measure without any family too)."""
    from scipy.stats import bootstrap

    out: dict = {}
    for key in ("peak_stress",) + CANDIDATES:
        worst = []
        for fam in families:
            a, b = values(reference, fam, key), values(other, fam, key)
            if a.size < 3 or b.size < 3:
                continue
            ci = bootstrap((a,), np.mean, n_resamples=9999, confidence_level=0.95,
                           random_state=np.random.default_rng(0)).confidence_interval
            half = 0.5 * (ci.high - ci.low)
            worst.append((abs(b.mean() - a.mean()) / half, fam, float(a.mean()),
                          float(b.mean()), float(half), int(a.size), int(b.size)))
        if worst:
            ratio, fam, mean_a, mean_b, half, na, nb = max(worst)
            out[key] = {"worst_family": fam, "shift": mean_b - mean_a,
                        "mean_reference": mean_a, "mean_other": mean_b,
                        "half_width_95": half, "shift_over_half_width": ratio, "n": [na, nb],
                        "stable": bool(ratio < 1.0)}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--docs", action="store_true", help="write docs/results.md's section")
    p.add_argument("--scheduler", help="a Dask scheduler's address (tcp://HOST:PORT)")
    p.add_argument("--divide", type=float, default=1.0,
                   help="IMPL-EX's step control over K >= 1 (its own folder: OUT is K's)")
    args = p.parse_args()
    if not args.divide >= 1:
        sys.exit(f"power study: --divide = {args.divide:g}: must be >= 1")
    if args.docs and args.divide != 1:
        sys.exit("power study: --docs writes the default step's section of docs/results.md; "
                 "a --divide run's is OUT/power.md")
    commit()
    try:
        runs, rows, _ = run_rounds(args.out, args.scheduler, args.divide)
        spread = rounding_spread(args.out, args.scheduler, runs, args.divide)
    except KeyboardInterrupt:
        print("power study: interrupted; the same command resumes it", file=sys.stderr)
        sys.exit(4)
    from power_report import write_outputs  # the figures and the markdown

    write_outputs(args.out, runs, rows, spread, args.docs, args.divide)


if __name__ == "__main__":
    main()
