"""Size effect in direct tension: geometrically similar specimens, nominal strength against
size, with the same aggregates (a script on the public API, docs/api.md).

    python cases/size_effect.py OUT [--full]

Writes OUT/size_effect.csv and OUT/size_effect.png; ``main`` returns the fitted exponent
d log(sigma_N) / d log(D) (negative: larger specimens are weaker; -1/2 is the LEFM limit).
The facets' l_t is 10 mm (a brittle mortar): with Table 1's 50 mm the quick sizes are all
far below l_t and fail almost plastically (measured: -0.006). Quick: one specimen per size
(seed 3), so the scatter of one mesostructure is in the fit; full: five sizes, three seeds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ldpm_implicit import Case, run

BASE = {"seed": 3, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
        "material": {"l_t": 10.0},     # a brittle mortar: l_t << D, a visible size effect
        "loading": {"kind": "tension", "platens": "bonded"}}


def main(out: str | Path, quick: bool = True) -> float:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scales = (1.0, 1.5, 2.25) if quick else (1.0, 1.5, 2.25, 3.375, 5.0625)
    seeds = (3,) if quick else (1, 2, 3)
    rows = []
    for s in scales:
        w, h = 30.0 * s, 40.0 * s
        peaks = [run(Case.from_dict(BASE, {"specimen.width": w, "specimen.height": h,
                                           "seed": seed}, name=f"size_{w:g}_seed{seed}")
                     ).summary["peak_stress"] for seed in seeds]
        rows.append((w, h, float(np.mean(peaks))))
        print(f"D = {w:g} mm: sigma_N = {np.mean(peaks):.3f} MPa ({len(peaks)} specimens)")
    D, sig = np.array([r[0] for r in rows]), np.array([r[2] for r in rows])
    slope = float(np.polyfit(np.log(D), np.log(sig), 1)[0])
    with open(out / "size_effect.csv", "w") as fh:
        fh.write("width_mm,height_mm,nominal_strength_mean_MPa\n")
        fh.writelines(f"{w:g},{h:g},{p:.6g}\n" for w, h, p in rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.loglog(D, sig, "o-", label=f"slope {slope:.3f}")
    ax.set_xlabel("specimen width D (mm)")
    ax.set_ylabel("nominal strength (MPa)")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "size_effect.png", dpi=150)
    plt.close(fig)
    print(f"d log(sigma_N) / d log(D) = {slope:.3f}")
    return slope


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/size_effect", "--full" not in sys.argv)
