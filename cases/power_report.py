"""The power study's outputs (cases/power_study.py): power.json, the figures (each family's
distribution of a measure; the mean envelopes with their 95 % bands), and the markdown of
docs/results.md's section "Deciding the findings", between its two marker lines."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from power_study import (
    CANDIDATES,
    ENERGY,
    MILDNESS,
    ROOT,
    ROUNDING_SEEDS,
    STUDY,
    pct,
    values,
)

from ldpm_implicit.io.curves import read_curve
from ldpm_implicit.io.study_outputs import stiff_machine_curve
from ldpm_implicit.studies import read_study

BEGIN, END = "<!-- power study: begin -->", "<!-- power study: end -->"
LABELS = {"peak_stress": "peak (MPa)", "post_peak_energy": "post-peak external work (N mm/mm)",
          "softening_modulus_lateral": "softening modulus vs lateral strain (MPa)",
          "dissipated_to_20pct": "dissipated, peak to 20 % (N mm/mm)",
          "dissipated_to_lateral_3": "dissipated, peak to 3 x its lateral strain (N mm/mm)",
          "envelope_at_1.5": "envelope at 1.5 x peak strain / peak",
          "envelope_at_2": "envelope at 2 x peak strain / peak",
          "envelope_mean_to_1.5": "mean envelope to 1.5 x peak strain / peak",
          "envelope_mean_to_2": "mean envelope to 2 x peak strain / peak"}


def cv_table(runs) -> list[str]:
    """Each candidate's coefficient of variation per family (and how many specimens lack it)."""
    fams = list(runs)
    lines = ["| measure | " + " | ".join(fams) + " | median CV | negative values |",
             "|---|" + "---|" * (len(fams) + 2)]
    for key in ("peak_stress",) + CANDIDATES:
        cvs, neg, cells = [], 0, []
        for fam in fams:
            v = values(runs, fam, key)
            cv = np.std(v, ddof=1) / abs(v.mean()) if v.size > 1 else np.nan
            cvs.append(cv)
            neg += int((v < 0).sum())
            missing = len(runs[fam]) - v.size
            cells.append(f"{cv:.2f}" + (f" ({missing} lack it)" if missing else ""))
        lines.append(f"| {LABELS[key]} | " + " | ".join(cells)
                     + f" | {np.nanmedian(cvs):.2f} | {neg} |")
    return lines


def t_95(n: int) -> float:
    """Student's factor of a 95 % interval of a mean of n values."""
    from scipy.stats import t

    return float(t.ppf(0.975, n - 1))


def _figures(out: Path, runs) -> list[str]:
    from ldpm_implicit.io.plots import _pyplot

    plt = _pyplot()
    keys = ("peak_stress", ENERGY, MILDNESS, "post_peak_energy")
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 4))
    rng = np.random.default_rng(0)
    fams = list(runs)
    for ax, key in zip(axes, keys):
        for i, fam in enumerate(fams):
            v = values(runs, fam, key)
            ax.plot(i + rng.uniform(-0.18, 0.18, v.size), v, "o", ms=3, alpha=0.5)
            half = t_95(v.size) * np.std(v, ddof=1) / np.sqrt(v.size)
            ax.errorbar(i, v.mean(), yerr=half, fmt="_", color="k", ms=18, capsize=4)
        ax.set_xticks(range(len(fams)), fams, rotation=40, fontsize=8)
        ax.set_title(LABELS[key], fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    strips = out / "power_distributions.png"
    fig.savefig(strips, dpi=130)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for fam in fams:
        curves = [read_curve(out / fam / f"seed_{r['seed']}" / "curve.csv") for r in runs[fam]]
        top = 2.0 * np.median([c["axial_strain"][np.argmax(c["axial_stress"])] for c in curves])
        grid = np.linspace(0.0, top, 200)
        ys = np.array([np.interp(grid, *stiff_machine_curve(c["axial_strain"],
                                                          c["axial_stress"])) for c in curves])
        m, half = ys.mean(0), t_95(len(ys)) * ys.std(0, ddof=1) / np.sqrt(len(ys))
        line, = ax.plot(1e3 * grid, m, label=f"{fam} ({len(ys)})")
        ax.fill_between(1e3 * grid, m - half, m + half, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("largest axial strain so far (‰)")
    ax.set_ylabel("axial stress (MPa)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    means = out / "power_mean_curves.png"
    fig.savefig(means, dpi=130)
    plt.close(fig)
    return [strips, means]


def markdown(runs, rows, record, spread, head: str, divide: float = 1.0) -> str:
    """``record``: every invocation's rounds (rounds.jsonl); ``divide``: the step control's
    divisor the runs took (1: the default step)."""
    fams = list(runs)
    n = {f: len(runs[f]) for f in fams}
    ran = sum(r["ran"] for r in record)
    wall = sum(r["wall_s"] for r in record)
    total = sum(r.get("wall_time_s") or 0.0 for f in fams for r in runs[f])
    level = rows[0]["level"] if rows else np.nan
    finer = "" if divide == 1 else f", IMPL-EX's step control / {divide:g}"
    command = ("out/power --docs" if divide == 1 else
               f"out/power_K{divide:g} --divide {divide:g}")
    # (a --divide run's section goes to its folder only: no markers, its figures there)
    lines = ([BEGIN, ""] if divide == 1 else []) + [
             f"## Deciding the findings: the power study (commit {head}{finer})", "",
             f"`.venv/bin/python cases/power_study.py {command}` (the rule in its "
             "docstring and below; resumable). Specimens a family: "
             + ", ".join(f"{f} {n[f]}" for f in fams)
             + f". {ran} specimens run (the rounding reruns included) in "
             f"{wall / 60:.1f} min of study on this machine's 2 cores, over "
             f"{len({r['round'] for r in record})} rounds of one or more invocations; the "
             "study's specimens' own wall times sum to "
             f"{total / 60:.1f} min.", "",
             "**The rule** (fixed before the runs): after each round of 5 seeds a family, "
             "every comparison gets a bootstrap (BCa, 9 999 resamples) interval of the "
             f"relative difference of the family means at the level {level:.4f} "
             "(= 1 − 0.05/8: Bonferroni over the 8 possible looks, so that stopping at a look "
             "keeps a verdict's error at 5 %). Findings (i) and (ii): decided when the "
             "interval excludes zero, *holds* on the paper's side, *does not hold* on the "
             "other. Finding (iii), *alike*: holds when the interval lies within ±10 %, does "
             "not hold when it lies wholly outside, else undecided. Stop after the round in "
             "which every comparison is decided, or at 40 a family.", "",
             "### Which measures", "",
             "Coefficients of variation per family on round 1 (seeds 1–5, the 30 specimens of "
             "`make study`), on which the measures were chosen:", ""]
    lines += cv_table({f: [r for r in runs[f] if r["seed"] <= 5] for f in fams})
    lines += ["", "and on all the study's specimens:", ""]
    lines += cv_table(runs)
    lines += ["", f"Reported for finding (ii): **{LABELS[ENERGY]}** (energy) and "
              f"**{LABELS[MILDNESS]}** (mildness); chosen on round 1's 30 specimens, before "
              "any later seed ran, as the energy and the softening measure with the smallest "
              "median CV that no snap-back can make negative (the facets' dissipation only "
              "grows; the envelope is what a stiff displacement-controlled test records).", "",
              "### Machine independence: the rounding spread", "",
              f"Seeds {min(ROUNDING_SEEDS)}–{max(ROUNDING_SEEDS)} of each family rerun with "
              "IMPL-EX's error target × (1 + 1e-12): the largest shift of a family mean "
              "against the half-width of that mean's 95 % interval over the same seeds.", "",
              "| measure | worst family | shift of its mean | 95 % half-width | ratio | "
              "decided on |", "|---|---|---|---|---|---|"]
    for key, s in spread.items():
        lines.append(f"| {LABELS[key]} | {s['worst_family']} | {s['shift']:+.4g} | "
                     f"{s['half_width_95']:.4g} | {s['shift_over_half_width']:.2f} | "
                     f"{'yes' if s['stable'] else 'no: the machine moves it'} |")
    lines += ["", "### The findings", "",
              "| finding | measure | second vs first | n | difference | interval at the "
              "rule's level | 95 % interval | verdict |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        stable = spread.get(r["measure"], {}).get("stable", True)
        v = r["verdict"] if stable else "not decided (rounding moves it)"
        lines.append(f"| ({r['finding']}) | {LABELS[r['measure']]} | {r['second']} vs "
                     f"{r['first']} | {r['n'][1]}/{r['n'][0]} | {pct(r['difference'])} | "
                     f"{pct(r['interval'][0])} … {pct(r['interval'][1])} | "
                     f"{pct(r['interval_95'][0])} … {pct(r['interval_95'][1])} | {v} |")
    if divide == 1:
        lines += ["", "![each family's distribution, mean and 95 % interval of the mean]"
                  "(figures/power_distributions.png)",
                  "![mean stiff-machine envelopes with 95 % bands]"
                  "(figures/power_mean_curves.png)", "", END]
    return "\n".join(lines) + "\n"


def run_commits(record) -> str:
    """The commits the rounds that ran specimens ran on (rounds.jsonl's, in order, each once;
    "unknown" where a round has none): the code of the study's numbers, not the HEAD at the
    report's time (a resumed invocation that ran nothing adds none)."""
    ran = (r.get("commit") or "unknown" for r in record if r.get("ran", 1))
    return ", ".join(dict.fromkeys(ran)) or "unknown"


def write_outputs(out: Path, runs, rows, spread, docs: bool, divide: float = 1.0) -> None:
    record = [json.loads(ln) for ln in (out / "rounds.jsonl").read_text().splitlines() if ln]
    # (this module's power_study is not the running __main__: its commit() would read HEAD
    # anew at the end, a later commit than the runs' if one landed meanwhile)
    head = run_commits(record)
    figures = _figures(out, runs)
    (out / "power.json").write_text(json.dumps(
        {"commit": head, "divide": divide, "families": list(read_study(STUDY).families),
         "rounds": record,
         "comparisons": rows, "rounding": spread, "specimens": runs},
        indent=1, default=float) + "\n")
    text = markdown(runs, rows, record, spread, head, divide)
    (out / "power.md").write_text(text)
    print(text)
    if docs:
        target = ROOT / "docs" / "results.md"
        doc = target.read_text()
        if BEGIN in doc and END in doc:
            doc = doc[:doc.index(BEGIN)] + text + doc[doc.index(END) + len(END) + 1:]
        else:
            doc = doc.rstrip("\n") + "\n\n" + text
        target.write_text(doc)
        for f in figures:
            shutil.copy(f, ROOT / "docs" / "figures" / f.name)
