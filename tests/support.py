"""What the tests share: the small cases (TOML text and mappings), the set-up of a path
problem, and a path followed with flat keyword settings split between the shared
PathSettings and the scheme's own Settings."""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ldpm_implicit import Case, Result, run
from ldpm_implicit.config import parse_case
from ldpm_implicit.geometry import generate_mesostructure
from ldpm_implicit.pipeline import path_problem
from ldpm_implicit.solvers.driver import SCHEMES, follow_path
from ldpm_implicit.solvers.path import PathSettings
from ldpm_implicit.solvers.problem import make_problem
from ldpm_implicit.tessellation import tessellate

# a small compression specimen (30 x 60 mm, 26 cells), as a case file's text
SMALL_TOML = """seed = 3
[specimen]
width = 30.0
height = 60.0
[aggregates]
d_min = 4.0
d_max = 8.0
fraction = 0.36
[loading]
kind = "compression"
platens = "frictionless"
"""


def run_text(text: str, folder: Path, **kw) -> Result:
    """The case file ``text`` (written to folder/case.toml) run through the API into
    folder/o, as ``ldpm run`` would; ``kw``: ``ldpm_implicit.run``'s options."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.toml").write_text(text)
    return run(Case.load(folder / "case.toml"), folder / "o", **kw)


def settings_of(scheme: str = "newton", **kw):
    """(PathSettings, the scheme's Settings) from flat keywords: the shared keys to the
    first, the rest to the second."""
    shared = {k: v for k, v in kw.items() if k in PathSettings.keys()}
    own = {k: v for k, v in kw.items() if k not in shared}
    return PathSettings(**shared), SCHEMES[scheme].settings(**own)


def follow(problem, scheme: str = "newton", on_step=None, **kw):
    """follow_path of ``problem`` with the flat keyword settings ``kw`` (settings_of)."""
    path, own = settings_of(scheme, **kw)
    return follow_path(problem, path, own, on_step=on_step)


def specimen(case_data: dict, kind: str = "compression", platens: str = "frictionless"):
    """(case, lattice, path problem) of a case mapping under uniaxial ``kind``."""
    case = parse_case({**case_data, "loading": {"kind": kind, "platens": platens}})
    lattice = tessellate(case, generate_mesostructure(case)[0])
    return case, lattice, path_problem(case, lattice)


def chain_problem(chain, params, petsc_options=None):
    """The softening chain's problem, its gauge the opening of the weak facet."""
    model = chain.model(params)
    gauge = np.zeros(model.n_dofs)
    gauge[3 * (chain.weak + 1) + 1], gauge[3 * chain.weak + 1] = 1.0, -1.0
    return make_problem(model, chain.lattice(), gauge, None, petsc_options)


def kill_when(cmd, curve: Path, rows: int, sig, also: Callable[[], bool] | None = None) -> int:
    """Start ``cmd``; send ``sig`` once curve.csv has ``rows`` data rows (and ``also()`` holds,
    when given); its exit code."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while p.poll() is None and time.monotonic() - t0 < 120:
        if (curve.exists() and curve.read_text().count("\n") >= rows + 3    # doc, header, 0
                and (also is None or also())):
            p.send_signal(sig)
            break
        time.sleep(0.002)
    p.wait(60)
    return p.returncode
