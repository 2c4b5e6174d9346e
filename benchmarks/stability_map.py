"""Stability map: every control method on scenes where methods are known to fail.

Scenes: the softening chain without (n = 3) and with a sharp snap-back (n = 20), a notched
tension specimen (crack-opening gauge at the notch mouth), and uniaxial compression of a small
specimen (lateral-expansion gauge). Each run: converged / failed and how (stop reason, jumps),
the post-peak level reached, steps, iterations, wall time. Writes docs/stability.md's table
(printed) and docs/stability_<scene>.png.

Run: .venv/bin/python benchmarks/stability_map.py   (about 10 minutes)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.cases_lib import Chain, band_gauge, notch, remove_facets  # noqa
from ldpm_implicit.config import parse_case  # noqa: E402
from ldpm_implicit.geometry import generate_mesostructure  # noqa: E402
from ldpm_implicit.mechanics.loading import Loading  # noqa: E402
from ldpm_implicit.mechanics.model import build_model, force_controlled  # noqa: E402
from ldpm_implicit.mechanics.params import FacetParams  # noqa: E402
from ldpm_implicit.scenes.uniaxial import lateral_gauge  # noqa: E402
from ldpm_implicit.solvers import newton_path  # noqa: E402
from ldpm_implicit.solvers.controls import CONTROLS  # noqa: E402
from ldpm_implicit.solvers.driver import SCHEMES, follow_path  # noqa: E402
from ldpm_implicit.solvers.path import PathSettings  # noqa: E402
from ldpm_implicit.solvers.problem import make_problem  # noqa: E402
from ldpm_implicit.tessellation import grid_tessellation  # noqa: E402

P = FacetParams()
# "_explicit": the same control with explicit softening (tensile history held in the step)
# "_implex": the same control with IMPL-EX steps; "explicit_dynamics": central difference
METHODS = [c for c in CONTROLS] + ["arc_length_spherical", "indirect_explicit",
                                   "dissipation_explicit", "displacement_implex",
                                   "indirect_implex", "explicit_dynamics"]


def chain_scene(n):
    chain = Chain(n)
    gauge = np.zeros(3 * (n + 3))
    gauge[3 * (chain.weak + 1) + 1], gauge[3 * chain.weak + 1] = 1.0, -1.0

    def build():
        return chain.model(P), gauge, gauge, chain.height, chain.b, chain.lattice()
    return build


def lattice_scene(kind):
    width, height = (40.0, 40.0) if kind == "tension" else (40.0, 80.0)
    case = parse_case({"seed": 3, "specimen": {"width": width, "height": height},
                       "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}})
    meso = generate_mesostructure(case)[0]
    lat = grid_tessellation(meso, case.spacing())
    if kind == "tension":
        lat = remove_facets(lat, notch(lat, 0.2 * width))
        gauge = band_gauge(lat, 0.5 * height, 8.0, x_max=0.2 * width + 8.0)
        report = gauge
    else:
        gauge = lateral_gauge(lat, 8.0)
        report = gauge

    def build():
        m = force_controlled(build_model(lat, P, Loading(kind, "bonded" if kind == "tension"
                                                          else "frictionless")))
        return m, gauge, report, height, width, lat
    return build


SCENES = {"chain_n3": chain_scene(3), "chain_n20": chain_scene(20),
          "notched_tension": lattice_scene("tension"), "compression": lattice_scene("compression")}


def run(scene, method, max_steps=400, time_limit=120.0):
    model, gauge, report, height, width, lattice = SCENES[scene]()
    problem = make_problem(model, lattice, gauge, report, height=height, width=width)
    control = "arc_length" if method.startswith("arc_length") else method
    control = control.removesuffix("_explicit").removesuffix("_implex")
    softening = "explicit" if method.endswith("_explicit") else "implicit"
    scheme = ("implex" if method.endswith("_implex") else
              "explicit_dynamics" if method == "explicit_dynamics" else "newton")
    if softening == "explicit" or scheme == "implex":   # short steps by design
        max_steps *= 10 if scheme == "implex" else 4
    if scheme == "explicit_dynamics":
        control = "displacement"
        max_steps = 10**6       # curve rows: its targets (or the time limit) end it
    settings = PathSettings(control=control, max_steps=max_steps,
                            initial_strain_step=2e-6 if scene.startswith("chain") else 2e-5,
                            stop_post_peak=0.1 if scene.startswith("chain") else 0.2)
    own = (newton_path.Settings(softening=softening, arc_length="spherical"
                                if method.endswith("spherical") else "cylindrical")
           if scheme == "newton" else SCHEMES[scheme].settings())
    t0 = time.perf_counter()
    deadline = t0 + time_limit

    def on_step(rec, q, state):
        if time.perf_counter() > deadline:
            raise TimeoutError

    try:
        res = follow_path(problem, settings, own, on_step=on_step)
        reason = res.stop_reason
    except TimeoutError:
        res, reason = None, f"time limit {time_limit:.0f} s"
    problem.destroy()
    return res, reason, time.perf_counter() - t0


def main(only: list[str] | None = None):
    """only: run these methods alone (rows to add to the table), no figures."""
    if only:
        for scene in SCENES:
            for method in only:
                res, reason, dt = run(scene, method)
                _row(scene, method, res, reason, dt)
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print("| scene | method | outcome | lowest post-peak load / peak | steps | iterations | "
          "loose steps | jumps | wall (s) | max out-of-balance |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for scene in SCENES:
        fig, ax = plt.subplots(figsize=(6, 4))
        for method in METHODS:
            res, reason, dt = run(scene, method)
            if not _row(scene, method, res, reason, dt):
                continue
            F = np.array([r.force for r in res.records])
            d = np.array([r.displacement for r in res.records])
            ok = "post-peak target" in reason
            jumps = sum(r.jump for r in res.records)
            line, = ax.plot(d, F, label=method, lw=1)
            if not ok or jumps:
                ax.plot(d[-1], F[-1], "x", color=line.get_color(), ms=8)
        if scene.startswith("chain"):
            chain = Chain(int(scene.split("n")[-1]))
            s = np.linspace(1e-3, 1.0, 400) * 0.95 * P.sigma_t
            ax.plot(chain.closed_form(P, s, np.ones_like(s, bool)), s * chain.b, "k:",
                    label="closed form", lw=1.5)
            ax.plot(chain.closed_form(P, s, np.zeros_like(s, bool)), s * chain.b, "k:", lw=1.5)
        ax.set_xlabel("platen displacement (mm)")
        ax.set_ylabel("platen force (N/mm)")
        ax.set_title(f"{scene}: x = method failed / jumped")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(ROOT / "docs" / f"stability_{scene}.png", dpi=130)
        plt.close(fig)


def _row(scene, method, res, reason, dt) -> bool:
    """Print the table row of a run; False if it has no steps."""
    if res is None or not res.records:
        print(f"| {scene} | {method} | failed: {reason} | – | – | – | – | – | {dt:.1f} |")
        return False
    F = np.array([r.force for r in res.records])
    k = int(np.argmax(F))
    low = F[k:].min() / F[k]
    ok = "post-peak target" in reason
    jumps = sum(r.jump for r in res.records)
    if "wrong branch" in reason:
        outcome = "wrong branch (turned back onto elastic unloading)"
    elif jumps:
        outcome = f"jump ({reason})" if not ok else "jump"
    else:
        outcome = "converged" if ok else f"failed: {reason}"
    oob = max((r.out_of_balance for r in res.records if not r.jump and
               np.isfinite(r.out_of_balance)), default=float("nan"))
    print(f"| {scene} | {method} | {outcome} | {low:.2f} | {len(F)} | "
          f"{res.iterations} | {res.loose_steps} | {jumps} | {dt:.1f} | {oob:.2%} |")
    return True


if __name__ == "__main__":
    main(sys.argv[1:] or None)
