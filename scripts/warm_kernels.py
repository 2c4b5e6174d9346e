"""Compile the numba kernels once, at set-up (scripts/setup.sh), into their on-disk cache:
a cold process spends ~18 s compiling them (measured on this 2-core machine), and every
process of the suite, of a study or of a cluster's workers would pay that on a fresh
checkout until one of them had written the cache. Two small runs, numbers only: a tension
specimen under Newton and the same under IMPL-EX (its own kernels: the extrapolation, the
stiffness floor, the secants in tension), which between them call every kernel.

Run: .venv/bin/python scripts/warm_kernels.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from ldpm_implicit import Case, run
from ldpm_implicit.io.output_settings import NUMBERS_ONLY

CASE = {"seed": 3, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
        "loading": {"kind": "tension", "platens": "bonded"},
        "output": NUMBERS_ONLY}


def main() -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ldpm_warm_") as tmp:
        for scheme, control in (("newton", "dissipation_secant"), ("implex", "displacement")):
            case = Case.from_dict(CASE, {"solver.scheme": scheme, "solver.control": control},
                                  name=f"warm_{scheme}")
            status = run(case, Path(tmp) / scheme).summary["status"]
            if status != "finished":
                raise SystemExit(f"warm_kernels: the {scheme} run ended {status!r}")
    print(f"warm_kernels: the compiled kernels are cached ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
