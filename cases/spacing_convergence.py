"""Convergence in the grid spacing h of the paper's tessellation: the total facet length
and the tensile peak against h, with the observed orders from log-log fits (a script on the
public API, docs/api.md).

    python cases/spacing_convergence.py OUT [--full]

The errors are taken against the finest spacing (h_min / 2). Writes
OUT/spacing_convergence.csv and .png; ``main`` returns the observed order of the facet
length's error (the tessellation converges at first order: a facet is traced on the grid
to within about one spacing).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ldpm_implicit import Case, generate, run, tessellate

BASE = {"seed": 3, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
        "loading": {"kind": "tension", "platens": "bonded"}}


def main(out: str | Path, quick: bool = True) -> float:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hs = np.array([0.8, 0.4, 0.2] if quick else [0.8, 0.4, 0.2, 0.1, 0.05])
    ref = hs[-1] / 2
    meso = generate(Case.from_dict(BASE))           # one mesostructure for every spacing
    length, peak, facets = [], [], []
    for h in [*hs, ref]:
        # the paper's straight facets: bent ones bend where a boundary strays more than a
        # tolerance tied to the spacing, so their shape itself would change with h
        case = Case.from_dict(BASE, {"tessellation.spacing": float(h),
                                     "tessellation.straight_facets": True}, name=f"h_{h:g}")
        lat = tessellate(case, meso)
        facets.append(dict(zip(map(tuple, np.sort(lat.facet_cells, axis=1)),
                               lat.facet_length())))
        length.append(float(lat.facet_length().sum()))
        peak.append(run(case).summary["peak_stress"])
        print(f"h = {h:g} mm: facet length {length[-1]:.2f} mm, peak {peak[-1]:.4f} MPa")
    length, peak = np.array(length), np.array(peak)
    # per facet, |L(h) - L_ref| summed over the pairs the reference has (a pair missing at h
    # counts with its whole length): the total alone lets errors of either sign cancel
    e_len = np.array([sum(abs(f.get(k, 0.0) - v) for k, v in facets[-1].items())
                      for f in facets[:-1]]) / length[-1]
    e_peak = np.abs(peak[:-1] - peak[-1]) / peak[-1]
    order_len = float(np.polyfit(np.log(hs), np.log(e_len), 1)[0])
    nz = e_peak > 0
    order_peak = float(np.polyfit(np.log(hs[nz]), np.log(e_peak[nz]), 1)[0]) \
        if nz.sum() >= 2 else float("nan")
    with open(out / "spacing_convergence.csv", "w") as fh:
        fh.write("spacing_mm,facet_length_mm,facet_length_error_l1,peak_MPa,peak_error\n")
        fh.writelines(f"{h:g},{a:.8g},{b:.4g},{c:.6g},{d:.4g}\n"
                      for h, a, b, c, d in zip(hs, length, e_len, peak, e_peak))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.loglog(hs, e_len, "o-", label=f"facet length, order {order_len:.2f}")
    ax.loglog(hs[nz], e_peak[nz], "s-", label=f"peak, order {order_peak:.2f}")
    ax.set_xlabel("grid spacing h (mm)")
    ax.set_ylabel(f"relative error (against h = {ref:g} mm)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "spacing_convergence.png", dpi=150)
    plt.close(fig)
    print(f"observed order: facet length {order_len:.2f}, peak {order_peak:.2f}")
    return order_len


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/spacing_convergence",
         "--full" not in sys.argv)
