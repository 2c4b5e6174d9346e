"""Size effect of notched beams in three-point bending (Hoover, Bazant et al. 2013's
geometry: span 2.176 D, length 2.4 D, notch a0 = 0.3 D, bearings 0.1 D; geometrically
similar, the same aggregates): nominal strength against depth, and Bazant's size-effect law
sigma_N = B f_t (1 + D / D0)^(-1/2) fitted to it (a script on the public API, docs/api.md).

    python cases/size_effect.py OUT [--full]

Writes OUT/size_effect.csv and OUT/size_effect.png; ``main`` returns the fit as a dict
(``slope``: d log(sigma_N) / d log(D) between the extreme sizes, negative when larger beams
are weaker, -1/2 the LEFM limit; ``B_ft`` (MPa) and ``D0`` (mm) of the law). Quick: depths
20, 40 and 80 mm of 2-4 mm aggregates, one seed; full: Hoover's depths 40, 93 and 215 mm
with 4-10 mm aggregates (d_max 10 mm, as the experiments'), three seeds. Quick beams write
their numbers only (no per-run figures or ParaView series); full ones every file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ldpm_implicit import Case
from ldpm_implicit.calibration import traced_run
from ldpm_implicit.io.output_settings import NUMBERS_ONLY

QUICK = {"d_min": 2.0, "d_max": 4.0, "fraction": 0.36, "enlargement": {"absolute": 0.5}}
FULL = {"d_min": 4.0, "d_max": 10.0, "fraction": 0.36, "grading": "fuller",
        "fuller_exponent": 0.5, "enlargement": {"absolute": 1.0}}
SPAN, LENGTH, NOTCH, BEARING = 2.176, 2.4, 0.3, 0.1     # x D


def beam(depth: float, aggregates: dict, seed: int = 1, notch: float = NOTCH) -> dict:
    """The case mapping of a beam of ``depth`` D (mm) at Hoover's proportions."""
    return {"name": f"beam_D{depth:g}_seed{seed}", "seed": seed,
            "specimen": {"width": LENGTH * depth, "height": depth},
            "aggregates": aggregates,
            "loading": {"kind": "three_point_bending", "span": SPAN * depth,
                        "bearing_width": BEARING * depth},
            "notch": {"depth": notch * depth}}


def size_effect_law(D: np.ndarray, sigma: np.ndarray) -> tuple[float, float]:
    """(B f_t, D0) of sigma_N = B f_t (1 + D/D0)^(-1/2) by least squares on
    1/sigma_N^2 = (1 + D/D0) / (B f_t)^2, linear in D."""
    b, a = np.polyfit(D, 1.0 / sigma**2, 1)
    return float(1.0 / np.sqrt(a)), float(a / b) if b > 0 else float("inf")


def save_size_axes(fig, ax, path: Path) -> None:
    """A size-effect figure's axes labelled and saved (also docs/validation.md's)."""
    import matplotlib.pyplot as plt

    ax.set_xlabel("depth D (mm)")
    ax.set_ylabel("nominal strength σ_N (MPa)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(out: str | Path, quick: bool = True) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    depths = (20.0, 40.0, 80.0) if quick else (40.0, 93.0, 215.0)
    seeds = (1,) if quick else (1, 2, 3)
    agg = QUICK if quick else FULL
    rows = []
    for D in depths:
        for seed in seeds:
            folder = out / f"D{D:g}_seed{seed}"    # a rerun resumes (or reuses) it
            data = beam(D, agg, seed)
            if quick:       # (the same numbers: [output] changes only the files written)
                data["output"] = NUMBERS_ONLY
            # a run whose control jumped over the softening is run again under the exact
            # dissipation control, then under CMOD control (calibration.traced_run)
            s, _ = traced_run(lambda extra, data=data, name=f"beam_D{D:g}_seed{seed}":
                              Case.from_dict(data, extra, name=name), folder, resume=True)
            rows.append((D, seed, s["peak_load"], s["nominal_strength"],
                         s["work_of_fracture"], s["complete"],
                         bool(s["work_of_fracture_traced"]), s["control"]))
            print(f"D = {D:g} mm, seed {seed}: P_max = {s['peak_load']:.2f} N/mm, sigma_N = "
                  f"{s['nominal_strength']:.3f} MPa, work of fracture "
                  f"{s['work_of_fracture']:.4f} N/mm ({s['control']}"
                  f"{'' if s['work_of_fracture_traced'] else ', not traced'})")
    data = np.array([r[:5] for r in rows], dtype=float)
    means = np.array([data[data[:, 0] == D, 3].mean() for D in depths])
    B_ft, D0 = size_effect_law(np.array(depths), means)
    slope = float(np.log(means[-1] / means[0]) / np.log(depths[-1] / depths[0]))
    with open(out / "size_effect.csv", "w") as fh:
        fh.write("depth_mm,seed,peak_load_N_per_mm,nominal_strength_MPa,"
                 "work_of_fracture_N_per_mm,complete,work_traced,control\n")
        fh.writelines(f"{D:g},{s},{p:.6g},{sn:.6g},{g:.6g},{c},{t},{ctl}\n"
                      for D, s, p, sn, g, c, t, ctl in rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.loglog(data[:, 0], data[:, 3], "o", mfc="none", label="model, each seed")
    d = np.geomspace(0.5 * depths[0], 2 * depths[-1], 50)
    ax.loglog(d, B_ft / np.sqrt(1 + d / D0), "-",
              label=f"SEL: B f_t = {B_ft:.2f} MPa, D0 = {D0:.3g} mm")
    save_size_axes(fig, ax, out / "size_effect.png")
    print(f"d log(sigma_N) / d log(D) = {slope:.3f}; SEL B f_t = {B_ft:.3f} MPa, "
          f"D0 = {D0:.3g} mm")
    return {"slope": slope, "B_ft": B_ft, "D0": D0, "rows": rows}


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/size_effect", "--full" not in sys.argv)
