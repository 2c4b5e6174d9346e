"""The coupling of a lattice zone with its elastic continuum, elastic (issue 32, item 2):
docs/adaptive.md's tables from the current code.

1. Half and half: a 60 x 120 mm lattice (2-4 mm aggregates) and the same lattice with a
   60 mm continuum on its right (the lattice's own E and nu), between frictionless platens:
   the whole's stress, the continuum's and the lattice's, over E eps.
2. Notched beams at Hoover's proportions (4-10 mm aggregates), the zone of ``--thresholds``
   cut from the whole beam's aggregates, against the full lattice: P/deflection and P/CMOD.

Run: .venv/bin/python benchmarks/bench_coupling.py [--depths 93,215] [--seeds 1,2,3]
[--thresholds 0.3,0.5,0.7]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))


def half_and_half(seeds) -> None:
    from test_continuum import AGG_SMALL, _solve

    from ldpm_implicit import Case
    from ldpm_implicit.continuum.elastic import triangle_areas
    from ldpm_implicit.continuum.region import surround
    from ldpm_implicit.continuum.zone import lattice_constants
    from ldpm_implicit.geometry import generate_mesostructure
    from ldpm_implicit.mechanics.loading import Loading
    from ldpm_implicit.tessellation import tessellate

    print("| seed | cells | E (MPa) | nu | whole / E eps | continuum / E eps | "
          "lattice / E eps |\n|---|---|---|---|---|---|---|")
    for seed in seeds:
        case = Case.from_dict({"seed": seed, "specimen": {"width": 60.0, "height": 120.0},
                               "aggregates": AGG_SMALL})
        lat = tessellate(case, generate_mesostructure(case)[0])
        const = lattice_constants(lat, case.material)
        cz = surround(lat, 120.0, 0.0, const, platens=(True, True))
        model, sol, f_lat = _solve(cz, case.material, Loading("compression", "frictionless"),
                                   0.01)
        e = const.E * 0.01 / 120.0
        sigma = np.concatenate(cz.continuum.stresses(sol["q"]))
        area = np.concatenate([triangle_areas(s.mesh) for s in cz.continuum.sides])
        chain_top = cz.continuum.sides[0].mesh.points[-1, 0]
        top = model.top_v_dof
        print(f"| {seed} | {lat.n_cells} | {const.E:.0f} | {const.nu:.3f} | "
              f"{-sol['f'][top] / 120.0 / e:.4f} | "
              f"{-np.average(sigma[:, 1], weights=area) / e:.4f} | "
              f"{-f_lat[top] / chain_top / e:.4f} |")


def beams(depths, seeds, thresholds) -> None:
    from test_continuum import _beam_case, _beam_stiffness

    from ldpm_implicit.continuum.zone import zone_lattice
    from ldpm_implicit.geometry import generate_mesostructure
    from ldpm_implicit.pipeline import tessellate

    print("| D (mm) | threshold | seed | zone share | cells (zone / full) | P/deflection "
          "ratio | P/CMOD ratio |\n|---|---|---|---|---|---|---|")
    for depth in depths:
        for seed in seeds:
            case = _beam_case(seed, 0.5, depth)
            meso, _ = generate_mesostructure(case)
            full_lattice = tessellate(case, meso)
            full = np.array(_beam_stiffness(case, full_lattice))
            for th in thresholds:
                case = _beam_case(seed, th, depth)
                lattice, _, _, info = zone_lattice(case, meso)
                r = np.array(_beam_stiffness(case, lattice)) / full
                print(f"| {depth:g} | {th:g} | {seed} | {info['share_of_specimen']:.2f} | "
                      f"{info['n_cells']} / {full_lattice.n_cells} | {r[0]:.4f} | "
                      f"{r[1]:.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--depths", default="93,215")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--thresholds", default="0.3,0.5,0.7")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    half_and_half([s + 2 for s in seeds])
    print()
    beams([float(d) for d in a.depths.split(",")], seeds,
          [float(t) for t in a.thresholds.split(",")])


if __name__ == "__main__":
    main()
