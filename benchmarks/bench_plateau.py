"""Where IMPL-EX's factorizations go past the peak, step by step, by load band and by size:
the speed benchmark's specimen (bench_schemes.py: the paper circles specimen, seed 1,
frictionless platens; ``--scale``: its sides x that) at IMPL-EX's defaults to 20 %
post-peak. Each step's solves are traced in order (it wraps implex.linear_step and
implex.correct, and ImplexScheme.commit for the facets that opened):

- ``L``: a linear step (the trial, a shortened retry, or the retry without extrapolation),
  one factorization;
- ``C3+`` / ``C3-``: a call of the corrections, its factorizations, and whether it left the
  step within the tolerance;

and each committed step counts its points that opened from compression losing their shear
(implex_law.openings_losing_shear, counted: the law's jump that marks a step). Prints,
by band (before the peak, then by the lowest load since it, x the peak): steps,
factorizations a step, the step length over the control's first (median, 90th percentile),
openings a step, and the three commonest sequences with their share of the band's
factorizations. The run is the one the benchmark's other tables make (its counts the same).
Run: .venv/bin/python benchmarks/bench_plateau.py [--scale S]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from bench_scaling import band_masks  # noqa: E402
from bench_schemes import specimen  # noqa: E402

import ldpm_implicit.solvers.implex as implex  # noqa: E402
from ldpm_implicit.pipeline import path_problem  # noqa: E402
from ldpm_implicit.solvers.driver import follow_path  # noqa: E402
from ldpm_implicit.solvers.implex_law import openings_losing_shear  # noqa: E402


class Trace:
    """Each step's sequence of solves and its openings, gathered by wrapping the scheme's
    calls (restored by ``close``)."""

    def __init__(self):
        self.current: list[str] = []
        self.steps: list[dict] = []
        self._saved = (implex.linear_step, implex.correct, implex.ImplexScheme.commit)
        linear_step, correct, commit = self._saved

        def traced_linear(*a, **k):
            self.current.append("L")
            return linear_step(*a, **k)

        def traced_correct(system, trial, c, ix, *a, **k):
            out = correct(system, trial, c, ix, *a, **k)
            self.current.append(f"C{out.factorizations}"
                                + ("+" if out.err <= ix.tolerance else "-"))
            return out

        def traced_commit(scheme, accepted):
            n = int(np.count_nonzero(openings_losing_shear(
                scheme.system.state, accepted.trial.res.state, scheme.ix.opening_shear)))
            rec = commit(scheme, accepted)
            self.steps.append({"sequence": " ".join(self.current), "openings": n,
                               "length": scheme.tau / scheme.first if scheme.first else 0.0})
            self.current = []
            return rec

        implex.linear_step, implex.correct = traced_linear, traced_correct
        implex.ImplexScheme.commit = traced_commit

    def close(self) -> None:
        implex.linear_step, implex.correct, implex.ImplexScheme.commit = self._saved


def factorizations(sequence: str) -> int:
    """The factorizations a traced sequence took."""
    return sum(1 if s == "L" else int(s[1:-1]) for s in sequence.split())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0,
                    help="the specimen's sides x this (default 1: the paper's 150 x 300 mm)")
    args = ap.parse_args(argv)
    if args.scale <= 0:
        ap.error(f"--scale: must be > 0, not {args.scale}")
    case, lattice, base = specimen(scale=args.scale)
    problem = path_problem(case, lattice)
    trace = Trace()
    t0 = time.perf_counter()
    try:
        res = follow_path(problem, replace(base, stop_post_peak=0.2), implex.Settings())
    finally:
        trace.close()
    wall = time.perf_counter() - t0
    problem.destroy()
    steps = trace.steps
    facts = np.array([factorizations(s["sequence"]) for s in steps])
    if len(steps) != len(res.records) or facts.sum() != res.factorizations:
        sys.exit(f"bench_plateau: the trace saw {len(steps)} steps and {facts.sum()} "
                 f"factorizations, the run made {len(res.records)} and {res.factorizations}: "
                 "implex's calls changed, and the trace no longer follows them")
    print(f"{lattice.n_cells} cells x{args.scale:g}: {len(steps)} steps, "
          f"{res.factorizations} factorizations ({facts.sum()} traced), {wall:.1f} s, "
          f"stop: {res.stop_reason}")
    print("| band (x the peak) | steps | factorizations a step | length / first: median "
          "(90th pct) | openings a step: mean (steps with any) | commonest sequences "
          "(share of the band's factorizations) |")
    print("|---|---|---|---|---|---|")
    for name, m in band_masks(res.records, (1.0, 0.9, 0.5, 0.4, 0.0), "before the peak"):
        idx = np.flatnonzero(m)
        if not len(idx):
            continue
        length = np.array([steps[i]["length"] for i in idx])
        opened = np.array([steps[i]["openings"] for i in idx])
        count = Counter(steps[i]["sequence"] for i in idx)
        total = facts[idx].sum()
        common = "; ".join(f"`{s}` {n}× ({n * factorizations(s) / total:.0%})"
                           for s, n in count.most_common(3))
        print(f"| {name} | {len(idx)} | {total / len(idx):.2f} | {np.median(length):.2f} "
              f"({np.percentile(length, 90):.2f}) | {opened.mean():.2f} "
              f"({np.count_nonzero(opened)}) | {common} |", flush=True)


if __name__ == "__main__":
    main()
