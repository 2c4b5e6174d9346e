"""A study's outputs: study.csv (a row per family), specimens.csv (a row per specimen),
mean_curves.png, mesostructures.png and failure_patterns.png, from the specimens' folders."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .curves import read_curve
from .files import read_json, write_text, write_with

RESUMABLE = ("running", "interrupted", "stopped")


def is_done(s: dict | None, curve: dict | None) -> bool:
    """A specimen is done when its summary says it finished (with a readable curve) or
    failed with a reason."""
    if s is None or "stop_reason" not in s or s.get("status") in RESUMABLE:
        return False
    return s.get("status") == "failed" or curve is not None




def read_curve_safe(path: Path):
    """curve.csv's columns, or None when it is missing or damaged."""
    try:
        c = read_curve(path)
    except (OSError, ValueError, IndexError):
        return None
    return c if c and len(c.get("step", [])) else None


def write_study_outputs(study, out: Path, jobs) -> None:
    """The study's tables and figures from its specimens' folders (``jobs``: (family,
    seed, folder)); a specimen not done is listed in specimens.csv only."""
    from ..tomltable import load_toml
    from .particles import read_particles
    from .plots import _pyplot, draw_mesostructure, save_cracks

    rows, curves, specimens, done = [], {}, [], set()
    for fam, seed, d in jobs:
        s = read_json(d / "summary.json")
        c = read_curve_safe(d / "curve.csv")
        specimens.append((fam, seed, s or {}))
        if not is_done(s, c):
            continue
        done.add(d)
        if s.get("status") == "failed" or c is None:
            continue
        curves.setdefault(fam, []).append(c)
        rows.append((fam, seed, s))
    _write_specimens(out / "specimens.csv", specimens)
    failed = {fam: sum(1 for f, _, s in specimens if f == fam and s.get("status") == "failed")
              for fam in study.families}
    table = [STUDY_COLUMNS]
    for fam in study.families:
        table.append(_family_row(fam, [s for f, _, s in rows if f == fam], failed[fam]))
    _write_csv(out / "study.csv", table)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for fam, cs in curves.items():
        top = min(c["axial_strain"].max() for c in cs)
        grid = np.linspace(0, top, 200)
        ys = np.array([np.interp(grid, *stiff_machine_curve(c["axial_strain"],
                                                          c["axial_stress"])) for c in cs])
        line, = ax.plot(1e3 * grid, ys.mean(0), label=f"{fam} ({len(cs)})")
        ax.fill_between(1e3 * grid, ys.min(0), ys.max(0), color=line.get_color(), alpha=0.2)
    ax.set_xlabel("axial strain (‰)")
    ax.set_ylabel("axial stress (MPa)")
    if curves:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    write_with(out / "mean_curves.png", lambda t: fig.savefig(t, dpi=150))
    plt.close(fig)
    firsts = [(fam, d) for fam in study.families for f, _, d in jobs
              if f == fam and d in done and (d / "particles.csv").exists()]
    seen, panels, mesos = set(), [], []
    for fam, d in firsts:
        if fam in seen:
            continue
        seen.add(fam)
        case = load_toml(d / "case.toml")
        meso = read_particles(d / "particles.csv", case["specimen"]["width"],
                              case["specimen"]["height"])
        mesos.append((fam, meso))
        if (d / "cracks.npz").exists():
            z = np.load(d / "cracks.npz")
            panels.append((meso, z["segments"], z["end"], fam))
    if mesos:
        fig, axes = plt.subplots(1, len(mesos), figsize=(2.0 * len(mesos), 4.5), squeeze=False)
        for ax, (fam, meso) in zip(axes[0], mesos):
            draw_mesostructure(ax, meso, fam)
        fig.tight_layout()
        write_with(out / "mesostructures.png", lambda t: fig.savefig(t, dpi=180))
        plt.close(fig)
    if panels:
        save_cracks(out / "failure_patterns.png", panels)


# study.csv's columns: peaks average only the specimens whose peak was passed (a run stopped
# while the load still rose has a last step, not a peak); complete: reached its target; a
# family with no finished specimen keeps its row (specimens = 0)
STUDY_COLUMNS = ("family", "specimens", "peak_stress_mean", "peak_stress_std",
                 "strain_at_peak_mean", "energy_to_20pct_post_peak_mean", "reached_20pct",
                 "E_apparent_mean", "peak_passed", "complete", "post_peak_energy_mean",
                 "post_peak_energy_std", "softening_modulus_lateral_mean",
                 "softening_modulus_lateral_std", "failed")
SPECIMEN_COLUMNS = ("peak_stress", "strain_at_peak", "reached_20pct_post_peak", "complete",
                    "max_out_of_balance", "energy_residual", "steps", "wall_time_s")


def _family_row(fam: str, ss: list[dict], failed: int) -> list[str]:
    """study.csv's row of one family from its finished specimens' summaries ``ss``."""
    passed = [x for x in ss if x.get("peak_passed", True)]

    def col(k, ss=ss):
        return np.array([np.nan if x.get(k) is None else x[k] for x in ss], dtype=float)

    def mean(v: np.ndarray) -> float:
        return float(np.mean(v)) if v.size else np.nan

    peaks = col("peak_stress", passed)
    return [fam, str(len(ss)), f"{mean(peaks):.4g}",
            f"{np.std(peaks, ddof=1) if len(passed) > 1 else 0:.3g}",
            f"{mean(col('strain_at_peak', passed)):.4g}",
            f"{mean(col('energy_to_20pct_post_peak')):.4g}",
            str(int(sum(bool(x.get("reached_20pct_post_peak")) for x in ss))),
            f"{mean(col('E_apparent')):.5g}", str(len(passed)),
            str(int(sum(bool(x.get("complete", True)) for x in ss))),
            *_mean_std(col("post_peak_energy")).split(","),
            *_mean_std(col("softening_modulus_lateral")).split(","), str(failed)]


def _write_csv(path: Path, table: list) -> None:
    """Rows through the csv module: a field with a comma or a quote is quoted, so a reader
    sees every row as wide as the header."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(table)
    write_text(path, buf.getvalue())


def _field(v) -> str:
    if v is None:
        return ""
    if isinstance(v, dict):       # a time split by stage (a generation's): its total
        return str(sum(x for x in v.values() if isinstance(x, (int, float))))
    return str(v)


def _write_specimens(path: Path, specimens) -> None:
    """One row per specimen: its status and, for a failed or unfinished one, the reason."""
    table = [("family", "seed", "status", *SPECIMEN_COLUMNS, "reason")]
    for fam, seed, s in specimens:
        reason = "" if s.get("status") == "finished" else str(s.get("stop_reason", "not run"))
        table.append((fam, seed, s.get("status", "not run"),
                      *(_field(s.get(k)) for k in SPECIMEN_COLUMNS), reason))
    _write_csv(path, table)


def _mean_std(values: np.ndarray) -> str:
    """'mean,std' of the finite values (std 0 for one, 'nan,nan' for none)."""
    v = values[np.isfinite(values)]
    if not v.size:
        return "nan,nan"
    return f"{np.mean(v):.4g},{np.std(v, ddof=1) if v.size > 1 else 0.0:.3g}"


def stiff_machine_curve(strain: np.ndarray, stress: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The curve a displacement-controlled test would record: against the largest strain so
    far, a snap-back (the strain falling back) becomes a drop at that strain; strictly
    increasing strains, the last stress at each, so that curves can be averaged."""
    reach = np.maximum.accumulate(strain)
    keep = np.append(reach[1:] > reach[:-1], True)      # the last point at each reach
    return reach[keep], stress[keep]
