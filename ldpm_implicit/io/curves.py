"""Nonlinear run outputs: curve.csv, curve.png and the summary figures of a load path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import write_with

# the scene's three measures (these: the uniaxial scene's, scenes/uniaxial.py), then the
# columns every run writes
SCENE_COLUMNS = ("axial_strain", "axial_stress", "lateral_strain")
COMMON_COLUMNS = ("dissipated_energy", "external_work", "iterations", "control",
                  "viscous_work", "stored_energy", "kinetic_energy", "out_of_balance", "jump",
                  "jump_work")
CURVE_COLUMNS = ("step", *SCENE_COLUMNS, *COMMON_COLUMNS)
# the meanings and units of the common columns (curve.json, docs/case_file.md)
COMMON_DOCS = {
    "step": "the accepted step (0: the unloaded start)",
    "dissipated_energy": "N mm per mm thickness: dissipated in the facets",
    "external_work": "N mm per mm: the platens' work; = stored + dissipated + viscous + "
                     "kinetic + jump_work up to energy_residual (summary.json)",
    "iterations": "the step's iterations (factorizations: IMPL-EX 1; explicit dynamics: the "
                  "explicit steps since the last row)",
    "control": "the step's control (relaxation: a damped step, a jump)",
    "viscous_work": "N mm per mm: damping of the relaxation steps and dynamic passages",
    "stored_energy": "N mm per mm: elastic energy in the facets",
    "kinetic_energy": "N mm per mm (dynamic schemes)",
    "out_of_balance": "||f_int - lambda f_hat||_inf of the full law at the accepted state / "
                      "the peak force so far",
    "jump": "1: a step the scheme marks as out of balance or dynamic",
    "jump_work": "N mm per mm: the out-of-balance work of the marked steps, and of the "
                 "out-of-balance they leave in the step after (what the jumps released)"}


START_ROW = (0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, "start", 0.0, 0.0, 0.0, 0.0, 0, 0.0)


def curve_columns(scene_columns: tuple[str, str, str] = SCENE_COLUMNS) -> tuple[str, ...]:
    """curve.csv's header: step, the scene's three measures, the common columns."""
    return ("step", *scene_columns, *COMMON_COLUMNS)


def record_row(r, height: float, width: float, measures: tuple | None = None) -> tuple:
    """curve.csv's row of one accepted step (a path.StepRecord); ``measures``: the scene's
    three (default: displacement / height, force / width, gauge / width)."""
    m = measures if measures is not None else (r.displacement / height, r.force / width,
                                               r.gauge / width)
    return (r.step, *m, r.dissipated, r.external_work, r.iterations, r.control, r.viscous,
            r.elastic_energy, r.kinetic, r.out_of_balance, int(r.jump), r.jump_work)


def curve_rows(records, height: float, width: float) -> list[tuple]:
    """One row per converged step, after a row for the unloaded start (step 0)."""
    start = [START_ROW] if records else []
    return start + [record_row(r, height, width) for r in records]


def format_row(r) -> str:
    return (f"{r[0]},{r[1]:.8g},{r[2]:.8g},{r[3]:.8g},{r[4]:.8g},{r[5]:.8g},"
            f"{r[6]},{r[7]},{r[8]:.8g},{r[9]:.8g},{r[10]:.8g},{r[11]:.4g},{r[12]},"
            f"{r[13]:.8g}\n")


def curve_text(rows, columns: tuple[str, ...] = CURVE_COLUMNS) -> str:
    """curve.csv's text: one header row, then the rows (plain CSV; the meanings: curve.json)."""
    return ",".join(columns) + "\n" + "".join(map(format_row, rows))


def column_docs(scene_docs: dict[str, str], columns: tuple[str, ...]) -> dict[str, str]:
    """curve.json's ``columns``: each column's meaning and unit, in the file's order."""
    docs = {**COMMON_DOCS, **scene_docs}
    return {c: docs.get(c, "") for c in columns}


def read_curve(path: str | Path) -> dict[str, np.ndarray]:
    """curve.csv as columns (numbers as floats, ``control`` as strings)."""
    text = Path(path).read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    names = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:] if ln]
    if rows and (not text.endswith("\n") or len(rows[-1]) != len(names)):
        rows.pop()          # a row cut short by a kill: the steps before it are whole
    out = {}
    for j, name in enumerate(names):
        col = [r[j] for r in rows]
        out[name] = np.array(col) if name == "control" else np.array(col, dtype=float)
    return out


def curve_summary(rows, stop_fraction: float = 0.2) -> dict[str, float]:
    """Peak, strain at peak, initial modulus, the work done up to the point where the stress
    first falls to ``stop_fraction`` of the peak after it (or to the end), and how exact the
    path is: the largest out-of-balance of the unmarked steps, the marked (jump) steps and
    the energy residual (external - stored - dissipated - viscous - kinetic - jump work) /
    external.
    ``peak_passed``: the stress fell to <= 98 % of the peak after it (a peak, not the last
    step of a run that stopped while rising)."""
    strain = np.array([r[1] for r in rows])
    stress = np.array([r[2] for r in rows])
    work = np.array([r[5] for r in rows])
    k = int(np.argmax(stress))
    after = np.flatnonzero((np.arange(len(stress)) > k) & (stress <= stop_fraction * stress[k]))
    end = int(after[0]) if after.size else len(stress) - 1
    steps = rows[1:]
    oob = np.array([r[11] for r in steps], dtype=float)
    jump = np.array([r[12] for r in steps], dtype=bool)
    unmarked = oob[~jump & np.isfinite(oob)]
    last = rows[-1]
    external = last[5]
    residual = (external - last[4] - last[8] - last[9] - last[10] - last[13]) / external \
        if external > 0 else 0.0
    post = stress[k + 1:]
    lateral = np.array([r[3] for r in rows])
    return {**post_peak_measures(stress, lateral, work, k, end if after.size else None),
            "peak_stress": float(stress[k]), "strain_at_peak": float(strain[k]),
            # the first step is elastic (it ends at the first facet's strength)
            "E_apparent": float(stress[1] / strain[1]) if len(strain) > 1 and strain[1]
            else None,
            "energy_to_20pct_post_peak": float(work[end]),
            "reached_20pct_post_peak": bool(after.size),
            "peak_passed": bool(post.size and post.min() <= 0.98 * stress[k]),
            "max_out_of_balance": float(unmarked.max()) if unmarked.size else None,
            "jump_steps": int(jump.sum()),
            "energy_residual": float(residual),
            "jump_work_fraction": float(last[13] / external) if external > 0 else 0.0}


def post_peak_measures(stress, lateral, work, k: int, end: int | None) -> dict:
    """Finding (ii) of the paper, per run: the work done from the peak to 20 % post-peak
    (N mm per mm; None if not reached) and the softening modulus against the lateral strain
    (monotonic under lateral control, unlike the axial one through snap-backs): 0.4 x peak
    over the lateral strain it takes to fall from 0.8 to 0.4 x peak (MPa; None if the run
    did not fall that far)."""
    peak = stress[k]

    def first_below(frac):
        idx = np.flatnonzero((np.arange(len(stress)) > k) & (stress <= frac * peak))
        return int(idx[0]) if idx.size else None

    i8, i4 = first_below(0.8), first_below(0.4)
    slope = None
    if i8 is not None and i4 is not None and lateral[i4] > lateral[i8]:
        slope = float(0.4 * peak / (lateral[i4] - lateral[i8]))
    return {"post_peak_energy": float(work[end] - work[k]) if end is not None else None,
            "softening_modulus_lateral": slope}


def save_curve_png(path: str | Path, rows, title: str = "", plot: tuple | None = None,
                   columns: tuple[str, ...] = CURVE_COLUMNS) -> None:
    """curve.png: the stress against the axial strain (per mil), or ``plot`` = (x column,
    y column, x label, y label) of a scene's ``columns``."""
    from .plots import _pyplot

    plt = _pyplot()
    if plot is None:
        x = 1e3 * np.array([r[1] for r in rows])
        y = np.array([r[2] for r in rows])
        x_label, y_label = "axial strain (‰)", "axial stress (MPa)"
    else:
        x = np.array([r[columns.index(plot[0])] for r in rows])
        y = np.array([r[columns.index(plot[1])] for r in rows])
        x_label, y_label = plot[2], plot[3]
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.plot(x, y, "-", lw=1.2)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    write_with(path, lambda t: fig.savefig(t, dpi=150))
    plt.close(fig)
