"""The platen effect in uniaxial compression (van Mier et al. 1997, RILEM TC 148-SSC): the
same concrete between frictionless, frictional (Coulomb, mu = 0.1) and bonded platens, at
slendernesses h/d = 1 and 2 (a script on the public API, docs/api.md).

    python cases/platen_effect.py OUT [--full]

Writes OUT/platen_effect.csv and OUT/platen_effect.png (stress against the platen
displacement, the measure whose post-peak curves of two heights coincide when the platens do
not restrain: a localized failure). ``main`` returns {platens: peak(h/d = 1) / peak(h/d = 2)}:
near 1 without friction, above 1 with it (the short specimen is confined over more of its
height). Quick: width 40 mm, 2-4 mm aggregates, one seed; full: width 100 mm, 4-8 mm,
three seeds. The study's scheme (IMPL-EX under the lateral-expansion control). Quick runs
write their numbers only (``[output]`` = NUMBERS_ONLY: no per-run figures or ParaView
series); full ones every file, to look at a specimen's cracks.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ldpm_implicit import Case, run
from ldpm_implicit.io.output_settings import NUMBERS_ONLY

PLATENS = (("frictionless", None), ("friction", 0.1), ("bonded", None))
SOLVER = {"scheme": "implex", "control": "indirect", "max_steps": 20000,
          "max_lateral_strain": 0.05, "stop_post_peak": 0.3}


def specimen(width: float, slenderness: float, platens: str, mu: float | None, seed: int,
             aggregates: dict) -> dict:
    loading = {"kind": "compression", "platens": platens}
    if mu is not None:
        loading["friction"] = mu
    return {"seed": seed, "specimen": {"width": width, "height": slenderness * width},
            "aggregates": aggregates, "loading": loading, "solver": SOLVER}


def main(out: str | Path, quick: bool = True) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    width = 40.0 if quick else 100.0
    seeds = (1,) if quick else (1, 2, 3)
    agg = ({"d_min": 2.0, "d_max": 4.0, "fraction": 0.36, "enlargement": {"absolute": 0.5}}
           if quick else {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36})
    rows, curves = [], {}
    for platens, mu in PLATENS:
        label = platens if mu is None else f"friction mu={mu:g}"
        for ratio in (1.0, 2.0):
            for seed in seeds:
                name = f"{platens}_h{ratio:g}_seed{seed}"
                folder = out / name
                data = specimen(width, ratio, platens, mu, seed, agg)
                if quick:   # (the same numbers: [output] changes only the files written)
                    data["output"] = NUMBERS_ONLY
                res = run(Case.from_dict(data, name=name), folder, resume=folder.exists())
                s = res.summary
                rows.append((label, ratio, seed, s["peak_stress"], s["complete"]))
                curves[(label, ratio, seed)] = (res.curve["axial_strain"] * ratio * width,
                                                res.curve["axial_stress"])
                print(f"{label}, h/d = {ratio:g}, seed {seed}: peak {s['peak_stress']:.2f} MPa")
    ratios = {}
    for platens, mu in PLATENS:
        label = platens if mu is None else f"friction mu={mu:g}"
        peak = {r: np.mean([x[3] for x in rows if x[0] == label and x[1] == r])
                for r in (1.0, 2.0)}
        ratios[label] = float(peak[1.0] / peak[2.0])
    with open(out / "platen_effect.csv", "w") as fh:
        fh.write("platens,slenderness,seed,peak_stress_MPa,complete\n")
        fh.writelines(f"{p},{r:g},{s},{pk:.6g},{c}\n" for p, r, s, pk, c in rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PLATENS), figsize=(10, 3.2), sharey=True)
    for ax, (platens, mu) in zip(axes, PLATENS):
        label = platens if mu is None else f"friction mu={mu:g}"
        for (lab, ratio, seed), (u, sig) in curves.items():
            if lab == label:
                ax.plot(u, sig, "-" if ratio == 1.0 else "--", lw=1,
                        label=f"h/d = {ratio:g}" if seed == seeds[0] else None)
        ax.set_title(f"{label}: peak ratio {ratios[label]:.2f}", fontsize=8)
        ax.set_xlabel("platen displacement (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("stress (MPa)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "platen_effect.png", dpi=150)
    plt.close(fig)
    print("peak(h/d = 1) / peak(h/d = 2): " + ", ".join(f"{k} {v:.3f}"
                                                       for k, v in ratios.items()))
    return {"ratios": ratios, "rows": rows}


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/platen_effect", "--full" not in sys.argv)
