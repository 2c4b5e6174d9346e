"""Schemes and scenes are plug-ins: a toy step scheme and a toy scene, registered from this
file alone, run end to end through ``ldpm_implicit.run``; the package has no import cycle;
curve.csv is plain CSV."""

from __future__ import annotations

import ast
import csv
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from support import SMALL_TOML

import ldpm_implicit
from ldpm_implicit import Case, run
from ldpm_implicit.errors import CaseError
from ldpm_implicit.scenes import SCENES, register_scene
from ldpm_implicit.scenes.uniaxial import LoadingCase, Uniaxial
from ldpm_implicit.settings import Checked, setting
from ldpm_implicit.solvers.driver import SCHEMES, register_scheme
from ldpm_implicit.solvers.path import PathResult, Peak, StepRecord
from ldpm_implicit.solvers.static import respond, solve_free

PACKAGE = Path(ldpm_implicit.__file__).parent


@dataclass(frozen=True)
class LinearSettings(Checked):
    """The toy scheme's [solver.linear_ramp]: equal displacement steps of an elastic solve."""

    SECTION: ClassVar[str] = "solver.linear_ramp"
    strain_step: float = setting(1e-4, lo=0.0, hi=1e-2, lo_open=True)


class LinearRamp:
    """A toy scheme: the elastic response scaled by the platen displacement, one step of
    ``strain_step`` x height at a time (the law never evaluated past the elastic solve)."""

    LOOP = ("step", "records", "track", "q")

    def __init__(self, problem, path, settings):
        self.system, self.path, self.settings = problem.system, path, settings
        self.height, self.report = problem.height, problem.reported
        model, asm = self.system.model, self.system.assembler
        respond(self.system, np.zeros(model.n_dofs))
        fh = model.load_direction[asm.free]
        self.unit = np.zeros(model.n_dofs)
        self.unit[asm.free] = solve_free(self.system, fh)          # under a unit force
        compliance = float(model.load_direction @ self.unit)        # mm per N/mm
        self.unit /= compliance                                     # unit platen displacement
        self.stiffness = 1.0 / compliance
        self.step, self.records, self.track = 0, [], Peak()
        self.q, self.max_steps = np.zeros(model.n_dofs), path.max_steps

    def attempt(self):
        return (self.step + 1) * self.settings.strain_step * self.height

    def commit(self, d):
        self.step += 1
        self.q = d * self.unit
        f = self.stiffness * d
        return StepRecord(step=self.step, force=f, displacement=d,
                          gauge=float(self.report @ self.q), external_work=0.5 * f * d,
                          internal_work=0.5 * f * d, elastic_energy=0.5 * f * d,
                          dissipated_tension=0.0, dissipated_compression=0.0, iterations=1,
                          control="linear_ramp", step_length=d / self.step,
                          out_of_balance=0.0)

    def next_length(self, rec):
        return None

    def result(self, stop, complete, wall):
        return PathResult(self.records, stop, [], self.step, 1, wall, self.q,
                          complete=complete)


class AxialGauge(Uniaxial):
    """A toy scene: uniaxial compression whose gauge is the platen's own displacement."""

    kinds = ("toy_axial",)
    columns = ("axial_strain", "axial_stress", "platen_gauge")
    column_docs = {**Uniaxial.column_docs, "platen_gauge": "platen displacement / width"}

    def parse(self, t):
        t.get("kind", str)
        platens = t.choice("platens", ("bonded", "frictionless"), "frictionless")
        t.finish()
        return LoadingCase("toy_axial", platens, 0.0)

    def model(self, lattice, material, loading, elastic=False):
        return super().model(lattice, material, replace(loading, kind="compression"),
                             elastic)

    def problem(self, lattice, material, loading, band, petsc_options=None):
        problem = super().problem(lattice, material, loading, band, petsc_options)
        problem.report = problem.system.model.load_direction.copy()
        return problem


@pytest.fixture
def plugins():
    register_scheme(name="linear_ramp", settings=LinearSettings, scheme=LinearRamp)
    register_scene(AxialGauge())
    yield
    SCHEMES.pop("linear_ramp")
    SCENES.pop("toy_axial")


def _case(text: str) -> Case:
    return Case.from_dict(__import__("tomllib").loads(text))


def test_a_toy_scheme_and_a_toy_scene_run_through_the_api(plugins, tmp_path):
    text = (SMALL_TOML.replace('kind = "compression"', 'kind = "toy_axial"')
            + '[solver]\nscheme = "linear_ramp"\nmax_steps = 5\n'
            + "[solver.linear_ramp]\nstrain_step = 2e-4\n")
    res = run(_case(text), tmp_path / "o")
    assert res.summary["scheme"] == "linear_ramp" and res.summary["steps"] == 5
    c = res.curve
    # the toy scheme's steps, the toy scene's column: the platen displacement over the width
    assert c["axial_strain"][1:] == pytest.approx(2e-4 * np.arange(1, 6), rel=1e-7)
    assert c["platen_gauge"] == pytest.approx(c["axial_strain"] * 60.0 / 30.0, rel=1e-6)
    # a linear path: stress over strain constant, the lattice's elastic modulus
    e = c["axial_stress"][1:] / c["axial_strain"][1:]
    assert np.ptp(e) < 1e-6 * e[0] and 5e3 < e[0] < 1e5
    columns = json.loads((tmp_path / "o" / "curve.json").read_text())["columns"]
    assert list(columns) == list(c) and "platen displacement" in columns["platen_gauge"]
    # the toy scheme's own table is checked as any other
    with pytest.raises(CaseError, match=r"\[solver.linear_ramp\] strain_step"):
        _case(text.replace("strain_step = 2e-4", "strain_step = 0.5"))


def test_curve_csv_is_plain_csv(tmp_path):
    text = SMALL_TOML + '[solver]\ncontrol = "indirect"\nscheme = "implex"\nmax_steps = 8\n'
    res = run(_case(text), tmp_path / "o")
    path = tmp_path / "o" / "curve.csv"
    table = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding=None)
    assert table.dtype.names == tuple(res.curve) and len(table) == 9
    assert table["axial_stress"] == pytest.approx(res.curve["axial_stress"])
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["control"] == "start" and float(rows[-1]["step"]) == 8


def _imports(path: Path, root: Path) -> set[str]:
    """The ldpm_implicit modules ``path`` (in the package at ``root``) imports, every import
    (function-level too)."""
    module = ".".join(path.relative_to(root.parent).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    if path.name == "__init__.py":
        module = package
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("ldpm_implicit")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            if not base.startswith("ldpm_implicit"):
                continue
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (names that are no module dropped)."""
    files = {".".join(p.relative_to(root.parent).with_suffix("").parts).removesuffix(
        ".__init__"): p for p in root.rglob("*.py")}
    return {m: {i for i in _imports(p, root) if i in files and i != m} for m, p in files.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph`` (each found once from its first module), by DFS."""
    found, state = [], {}

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                found.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    return found


def test_the_package_has_no_import_cycle():
    # a module's parent package is imported first, so a package's __init__ importing its
    # submodules is no cycle unless a submodule imports the package back
    assert cycles(import_graph()) == []


def test_the_cycle_finder_finds_an_added_cycle(tmp_path):
    pkg = tmp_path / "ldpm_implicit"
    (pkg / "solvers").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "config.py").write_text("from .solvers import driver\n")
    (pkg / "solvers" / "__init__.py").write_text("")
    (pkg / "solvers" / "driver.py").write_text("def f():\n    from ..config import Case\n")
    assert cycles(import_graph(pkg)) == [["ldpm_implicit.config",
                                          "ldpm_implicit.solvers.driver",
                                          "ldpm_implicit.config"]]


def test_the_case_file_reference_lists_every_setting_as_the_settings_say():
    """docs/case_file.md's solver rows are those scripts/case_file_tables.py prints from the
    Settings dataclasses: a new setting, a changed default or range fails here until the
    docs are regenerated."""
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("case_file_tables",
                                                  root / "scripts" / "case_file_tables.py")
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    docs = (root / "docs" / "case_file.md").read_text().splitlines()
    from ldpm_implicit.solvers.path import PathSettings

    wanted = tables.rows(PathSettings) + [r for name in ("newton", "implex",
                                                         "explicit_dynamics")
                                          for r in tables.rows(SCHEMES[name].settings)]
    assert len(wanted) > 40
    missing = [r for r in wanted if r not in docs]
    assert not missing, f"{len(missing)} rows differ, first: {missing[0]}"
