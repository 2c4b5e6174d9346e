"""The tables of docs/results.md from a study's output folder (``ldpm study ... -o DIR``).

Per family: peak stress, strain at peak, apparent modulus, post-peak energy (work from the
peak to 20 % post-peak) and softening modulus against the lateral strain (0.4 x peak over the
lateral strain from 0.8 to 0.4 x peak), mean +- std with standard errors; the exactness
columns (max out-of-balance, jump steps, energy residual, complete); and the paper's three
findings as differences over their standard errors. Run:
    .venv/bin/python cases/study_report.py out/study
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

FAMILIES = ("circles", "ellipses_2", "ellipses_3", "squares", "rectangles_2", "rectangles_3")


def load(out: Path) -> dict[str, list[dict]]:
    from ldpm_implicit.io.curves import read_curve

    runs: dict[str, list[dict]] = {}
    for fam in FAMILIES:
        for d in sorted((out / fam).glob("seed_*")):
            s = d / "summary.json"
            data = json.loads(s.read_text()) if s.exists() else {}
            if "stop_reason" in data:           # a finished run (not one still generating)
                # dynamic passages: the steps whose damping work grew
                visc = read_curve(d / "curve.csv")["viscous_work"]
                data["passages"] = int((np.diff(visc) > 0).sum())
                runs.setdefault(fam, []).append(data)
    return runs


def stats(values) -> tuple[float, float, float, int]:
    v = np.array([x for x in values if x is not None], dtype=float)
    if not v.size:
        return np.nan, np.nan, np.nan, 0
    sd = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
    return float(v.mean()), sd, sd / np.sqrt(v.size), int(v.size)


def versus(runs, key, a, b) -> str:
    ma, _, sa, _ = stats(s.get(key) for s in runs[a])
    mb, _, sb, _ = stats(s.get(key) for s in runs[b])
    se = np.hypot(sa, sb)
    return f"{b} vs {a}: {mb / ma - 1:+.1%} ({abs(mb - ma) / se:.1f} x SE)" if se > 0 else "-"


def main(out: Path) -> None:
    runs = load(out)
    print("| family | n | peak (MPa) | strain at peak (‰) | E_apparent (MPa) | "
          "post-peak energy to 20 % (N mm/mm) | softening modulus vs lateral strain (MPa) | "
          "reached 20 % | max out-of-balance | jump steps | passages | energy residual | "
          "jump work | complete | steps | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for fam, ss in runs.items():
        pk = stats(s["peak_stress"] for s in ss)
        ep = stats(s.get("strain_at_peak") for s in ss)
        E = stats(s.get("E_apparent") for s in ss)
        W = stats(s.get("post_peak_energy") for s in ss)
        H = stats(s.get("softening_modulus_lateral") for s in ss)
        oob = max((s.get("max_out_of_balance") or 0.0) for s in ss)
        jumps = [s.get("jump_steps", 0) for s in ss]
        eres = [abs(s.get("energy_residual", np.nan)) for s in ss]
        jw = [s.get("jump_work_fraction", np.nan) for s in ss]
        print(f"| {fam} | {len(ss)} | {pk[0]:.2f} ± {pk[1]:.2f} | {1e3 * ep[0]:.2f} | "
              f"{E[0]:.0f} | {W[0]:.0f} ± {W[1]:.0f} ({W[3]}) | {H[0]:.0f} ± {H[1]:.0f} "
              f"({H[3]}) | {sum(bool(s.get('reached_20pct_post_peak')) for s in ss)} | "
              f"{oob:.2%} | {min(jumps)}–{max(jumps)} | "
              f"{sum(s['passages'] for s in ss)} | ≤ {max(eres):.1%} | "
              f"{min(jw):+.1%} … {max(jw):+.1%} | "
              f"{sum(bool(s.get('complete')) for s in ss)} | "
              f"{min(s['steps'] for s in ss)}–{max(s['steps'] for s in ss)} | "
              f"{min(s['wall_time_s'] for s in ss):.0f}–{max(s['wall_time_s'] for s in ss):.0f} |")
    print()
    for key, label in (("peak_stress", "peak"), ("post_peak_energy", "post-peak energy"),
                       ("softening_modulus_lateral", "softening modulus")):
        pairs = [("circles", "ellipses_2"), ("circles", "ellipses_3"),
                 ("squares", "rectangles_2"), ("squares", "rectangles_3"),
                 ("ellipses_2", "rectangles_2"), ("ellipses_3", "rectangles_3")]
        print(f"- {label}: " + "; ".join(versus(runs, key, a, b) for a, b in pairs
                                       if a in runs and b in runs))
    # a specimen that falls from 0.8 to 0.4 x its peak at nearly constant lateral expansion
    # has a modulus orders of magnitude over the others' and sets its family's mean alone
    # (circles seed 1 at 341af4a: 441 651 MPa against 1919-3765): the medians beside it
    for key, label in (("post_peak_energy", "post-peak energy"),
                       ("softening_modulus_lateral", "softening modulus")):
        print(f"- {label}, medians: " + "; ".join(
            f"{fam} {np.median([s[key] for s in ss if s.get(key) is not None]):.0f}"
            for fam, ss in runs.items() if any(s.get(key) is not None for s in ss)))
    walls = [s["wall_time_s"] for ss in runs.values() for s in ss]
    print(f"\nwall time per specimen: {min(walls):.0f}–{max(walls):.0f} s "
          f"(median {np.median(walls):.0f} s), {len(walls)} specimens")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/study"))
