"""Parameter sweep: the facets' tensile strength sigma_t against the specimen's direct
tensile strength (a script on the public API, docs/api.md).

    python cases/strength_sweep.py OUT [--full]

Writes OUT/strength_sweep.csv and .png; ``main`` returns the least ratio between successive
specimen strengths (> 1: the strength grows monotonically with sigma_t) and prints the
slope d f_t / d sigma_t of a linear fit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ldpm_implicit import Case, run

BASE = {"seed": 3, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
        "loading": {"kind": "tension", "platens": "bonded"}}


def main(out: str | Path, quick: bool = True) -> float:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sigma_t = (2.5, 3.7, 5.0) if quick else tuple(np.linspace(2.0, 6.0, 9))
    strength = []
    for st in sigma_t:
        res = run(Case.from_dict(BASE, {"material.sigma_t": float(st)},
                                 name=f"sigma_t_{st:g}"))
        strength.append(res.summary["peak_stress"])
        print(f"sigma_t = {st:g} MPa: f_t = {strength[-1]:.3f} MPa")
    st, ft = np.array(sigma_t), np.array(strength)
    slope = float(np.polyfit(st, ft, 1)[0])
    growth = float(np.min(ft[1:] / ft[:-1]))
    with open(out / "strength_sweep.csv", "w") as fh:
        fh.write("facet_sigma_t_MPa,specimen_tensile_strength_MPa\n")
        fh.writelines(f"{a:g},{b:.6g}\n" for a, b in zip(st, ft))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.plot(st, ft, "o-", label=f"slope {slope:.3f}")
    ax.set_xlabel("facet tensile strength sigma_t (MPa)")
    ax.set_ylabel("specimen tensile strength (MPa)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "strength_sweep.png", dpi=150)
    plt.close(fig)
    print(f"d f_t / d sigma_t = {slope:.3f}; least ratio of successive strengths {growth:.3f}")
    return growth


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/strength_sweep", "--full" not in sys.argv)
