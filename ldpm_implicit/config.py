"""Case files: TOML read into validated dataclasses.

Each section is read by the module that owns it: ``[specimen]`` and ``[aggregates]`` by
geometry/inputs.py, ``[tessellation]`` by tessellation/inputs.py, ``[material]`` by
mechanics/params.py, ``[loading]`` by its scene (scenes/), ``[solver]`` by solvers/path.py
(the keys every scheme shares) and ``[solver.<scheme>]`` by that scheme's Settings
(solvers/driver.py's registry); docs/case_file.md lists every default. Every invalid value
raises :class:`CaseError` with a one-line message naming the field (``[section] key``) and its
range. No module this one reads imports it.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .continuum.inputs import ModelConfig, parse_model
from .errors import CaseError
from .geometry.inputs import (  # noqa: F401 (the case's dataclasses, by their old names)
    DEFAULTS,
    MAX_SIZE_RATIO,
    Aggregates,
    Distribution,
    Enlargement,
    Grading,
    Specimen,
    parse_aggregates,
    parse_specimen,
)
from .io.output_settings import Output, parse_output
from .mechanics.params import Material, parse_material
from .scenes import LoadingCase, scene_for  # noqa: F401
from .solvers.driver import SCHEMES, check_control, scheme_entry
from .solvers.path import PathSettings
from .tessellation.inputs import Tessellation, parse_tessellation
from .tomltable import Table, load_toml

HASH_STAGES = ("particles", "lattice", "run")    # what Case.inputs_hash hashes
# the flat [solver] keys before each scheme had its table: where each went
MOVED = {"newton": "[solver.newton] method", "arc_length": "[solver.newton] arc_length",
         "softening": "[solver.newton] softening",
         "explicit_tolerance": "[solver.newton] explicit_tolerance",
         "extrapolate": "[solver.newton] extrapolate",
         "relaxation_steps": "[solver.newton] relaxation_steps",
         "relaxation_viscosity": "[solver.newton] relaxation_viscosity",
         "damping": "[solver.explicit_dynamics] damping",
         "periods_per_permil": "[solver.explicit_dynamics] periods_per_permil",
         **{f"implex_{k}": f"[solver.implex] {k}"
            for k in ("tolerance", "target", "softening_target", "balance",
                      "softening_balance", "mark_openings")}}


@dataclass(frozen=True)
class SolverConfig:
    """A case's [solver]: ``petsc_options`` (PETSc options under the prefix ldpm_, e.g.
    ksp_type = "cg"), ``path`` (the keys every scheme shares: control, targets, safety
    stops; solvers/path.PathSettings), ``scheme`` (a registered step scheme's name) and
    ``settings`` (its Settings, from [solver.<scheme>]; docs/solvers.md)."""

    petsc_options: dict = field(default_factory=dict)
    path: PathSettings = field(default_factory=PathSettings)
    scheme: str = "newton"
    settings: Any = None

    @property
    def control(self) -> str:
        return self.path.control

    def scheme_settings(self):
        """The chosen scheme's Settings (its defaults where none were given)."""
        return self.settings if self.settings is not None else \
            scheme_entry(self.scheme).settings()


@dataclass(frozen=True)
class Case:
    name: str
    seed: int
    specimen: Specimen
    aggregates: Aggregates
    tessellation: Tessellation = field(default_factory=Tessellation)
    material: Material = field(default_factory=Material)
    loading: Any = None      # the scene's settings ([loading]; scenes/), e.g. LoadingCase
    solver: SolverConfig = field(default_factory=SolverConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    output: Output = field(default_factory=Output)
    source: Path | None = field(default=None, compare=False)
    data: dict | None = field(default=None, compare=False, repr=False)   # the mapping read

    @classmethod
    def load(cls, path: str | Path, overrides: dict | None = None) -> Case:
        """A case file, validated, with ``overrides`` (dotted keys: {"specimen.width": 40.0})
        applied first and checked exactly as the file is (one-line CaseErrors)."""
        path = Path(path)
        data = apply_overrides(include_material(load_toml(path, "case file"), path.parent),
                               overrides)
        return replace(parse_case(data, default_name=path.stem), source=path)

    @classmethod
    def from_dict(cls, mapping: dict, overrides: dict | None = None,
                  name: str = "case") -> Case:
        """A case from a mapping laid out as the case file (``Case.load``'s checks)."""
        if not isinstance(mapping, dict):
            raise CaseError(f"case: expected a mapping of tables, got {type(mapping).__name__}")
        return parse_case(apply_overrides(mapping, overrides), default_name=name)

    def inputs_hash(self, stage: str = "run") -> str:
        """A hash of the inputs that make this stage's outputs: "particles" (seed, specimen,
        aggregates), "lattice" (and the tessellation), "run" (and material, loading,
        solver, and [output] where it is not the default; not the wall-time cap, a safety
        stop). Cached outputs are reused only when it matches."""
        if stage not in HASH_STAGES:
            raise CaseError(f"inputs_hash: stage {stage!r} is not one of "
                            f"{', '.join(HASH_STAGES)}")
        parts = {"seed": self.seed, "specimen": self.specimen, "aggregates": self.aggregates}
        if self.model.adaptive:     # (a zone's particles: off, the hashes are as before)
            parts["model"] = self.model
        if stage in ("lattice", "run"):
            parts["tessellation"] = self.tessellation
            parts["spacing_mm"] = self.spacing()
        if stage == "run":
            parts.update(material=self.material, loading=self.loading,
                         solver=replace(self.solver, path=replace(
                             self.solver.path, max_wall_time=float("inf"))))
            if not self.output.default:   # (the files a run writes; default: hashes as before)
                parts["output"] = self.output
        text = json.dumps(_plain(parts), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def require_loading(self) -> Any:
        if self.loading is None:
            raise CaseError("[loading]: required section missing (kind, displacement)")
        return self.loading

    def default_spacing(self) -> float:
        """Grid spacing (mm) from the scene: 0.4 x the designed mortar gap, <= d_min / 10."""
        agg = self.aggregates
        e = agg.enlargement
        gap = e.value if e.kind == "absolute" else e.value * agg.d_min
        cap = agg.d_min / 10.0
        return float(min(0.4 * gap, cap)) if gap > 0 else float(cap)

    def spacing(self) -> float:
        return self.tessellation.spacing or self.default_spacing()


# --------------------------------------------------------------------------- readers
def read_case(path: str | Path, overrides: dict | None = None) -> Case:
    """Read and validate a case file; raises CaseError on any problem."""
    return Case.load(path, overrides)


def include_material(data: dict, base: Path) -> dict:
    """``[material] file = "material.toml"`` (relative to ``base``, the case file's folder):
    that file's [material] table (e.g. ``ldpm calibrate``'s) under the keys given beside it."""
    table = data.get("material")
    if not isinstance(table, dict) or "file" not in table:
        return data
    name = table["file"]
    if not isinstance(name, str):
        raise CaseError(f"[material] file: expected a string, got {type(name).__name__}")
    included = load_toml(base / name, "material file")
    if not isinstance(included.get("material"), dict) or set(included) != {"material"}:
        raise CaseError(f"[material] file = {name!r}: expected a file of one [material] "
                        "table (ldpm calibrate's material.toml)")
    rest = {k: v for k, v in table.items() if k != "file"}
    return {**data, "material": {**included["material"], **rest}}


def _copy(value):
    try:
        return copy.deepcopy(value)
    except RecursionError:
        raise CaseError("overrides: nested too deep to be a case (its tables are at most "
                        "three deep)") from None


def apply_overrides(data: dict, overrides: dict | None) -> dict:
    """A copy of ``data`` with each dotted key of ``overrides`` set ("solver.control")."""
    if overrides is not None and not isinstance(overrides, Mapping):
        raise CaseError(f"overrides: expected a mapping of dotted keys to values (such as "
                        f"{{'specimen.width': 40.0}}), got {type(overrides).__name__}")
    out = _copy(data)
    for key, value in (overrides or {}).items():
        parts = key.split(".") if isinstance(key, str) else []
        if not parts or not all(parts):
            raise CaseError(f"overrides: {key!r}: expected a dotted key such as "
                            "'specimen.width'")
        table = out
        for k, part in enumerate(parts[:-1]):
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise CaseError(f"overrides: {key}: {'.'.join(parts[:k + 1])} is a value, "
                                "not a table")
        table[parts[-1]] = _copy(value)
    return out


def _plain(obj):
    """Dataclasses, tuples and floats as JSON-ready values (a stable text to hash)."""
    if dataclasses.is_dataclass(obj):
        # a field added later with metadata "hash_default" is left out at its default: the
        # runs made before it keep their hashes (and stay resumable)
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.compare and not (f.metadata.get("hash_default")
                                      and getattr(obj, f.name) == f.default)}
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    return obj


def parse_case(data: dict, default_name: str = "case") -> Case:
    if not isinstance(default_name, str):
        raise CaseError(f"name: expected a string, got {type(default_name).__name__}")
    root = Table(data, "")
    name = root.get("name", str, default_name)
    seed = root.integer("seed", lo=0)
    specimen = parse_specimen(root.table("specimen", required=True))
    aggregates = parse_aggregates(root.table("aggregates", required=True), specimen)
    tess = parse_tessellation(root.table("tessellation"), specimen.width, specimen.height)
    material = parse_material(root.table("material"))
    loading, defaults = None, {}
    if "loading" in data:
        loading = parse_loading(root.table("loading"), root, specimen)
        defaults = scene_defaults(loading)
    root.used.add("loading")
    solver_table = root.table("solver")
    solver = parse_solver(Table(_merged(defaults, solver_table.data), solver_table.path))
    if solver.control == "cmod" and "cmod" not in scene_of(loading).columns:
        raise CaseError("[solver] control = \"cmod\": only a scene with a crack mouth has "
                        "it ([loading] kind = \"three_point_bending\"); \"indirect\" follows "
                        "this scene's gauge")
    model = parse_model(root.table("model"))
    if model.adaptive and not hasattr(scene_of(loading), "zone"):
        raise CaseError("[model] adaptive = true: this scene has no zone of particles to "
                        "choose ([loading] kind = \"three_point_bending\" has one)")
    if model.adaptive and model.grow and solver.scheme != "newton":
        raise CaseError(f"[model] grow = true: the zone grows under [solver] scheme = "
                        f"\"newton\" only (here {solver.scheme!r}); set grow = false for an "
                        "a-priori zone")
    output = parse_output(root.table("output"))
    root.finish()
    return Case(name, seed, specimen, aggregates, tess, material, loading, solver, model,
                output, data=data)


def parse_loading(t: Table, root: Table | None = None, specimen: Specimen | None = None):
    """[loading], read by the scene its ``kind`` names, with the further tables it reads
    (``Scene.tables``, e.g. [notch]) from ``root``, and checked against the specimen."""
    scene = scene_for(t.get("kind", str))
    extra = {name: root.table(name) for name in getattr(scene, "tables", ())
             if root is not None and name in root.data}
    loading = scene.parse(t, **extra)
    if specimen is not None:
        shapes = getattr(scene, "shapes", ("rectangle",))
        if specimen.shape not in shapes:
            raise CaseError(f"[loading] kind = {loading.kind!r}: a {specimen.shape} specimen "
                            f"cannot take it (its shapes: {', '.join(shapes)}; a disk: kind "
                            "= \"splitting\")")
        if hasattr(scene, "check"):
            scene.check(loading, specimen)
    return loading


def scene_of(loading):
    """The scene of a parsed [loading] (None: the uniaxial one, whose kinds need none)."""
    return scene_for(loading.kind if loading is not None else "compression")


def _merged(defaults: dict, data: dict) -> dict:
    """``data`` over ``defaults``, table by table ({"newton": {...}} merges key by key)."""
    out = dict(defaults)
    for key, value in data.items():
        out[key] = (_merged(out[key], value) if isinstance(value, dict)
                    and isinstance(out.get(key), dict) else value)
    return out


def scene_defaults(loading) -> dict:
    """The [solver] keys a scene sets unless the case file does (a bent beam: "cmod")."""
    hook = getattr(scene_of(loading), "solver_defaults", None)
    return dict(hook(loading)) if hook is not None else {}


def parse_solver(t: Table) -> SolverConfig:
    """[solver] (the shared keys) and its scheme's [solver.<scheme>] table; the tables of
    the other registered schemes, if present, are checked too."""
    for key, new in MOVED.items():
        if key in t.data and not (key == "newton" and isinstance(t.data[key], dict)):
            raise CaseError(f"{t.name(key)}: moved to {new}")
    opts = t.get("petsc_options", dict, {})
    options = {}
    for key, value in opts.items():
        if not isinstance(key, str) or not key.lstrip("-"):
            raise CaseError(f"[solver.petsc_options] {key!r}: an option's name must be a "
                            "non-empty string (e.g. ksp_type)")
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise CaseError(f"[solver.petsc_options] {key}: must be a string or number")
        options[str(key).lstrip("-")] = str(value)
    entry = scheme_entry(t.get("scheme", str, "newton"))
    tables = {}
    for name, other in SCHEMES.items():
        if name in t.data or name == entry.name:
            tables[name] = other.settings.parse(t.table(name))
    path = PathSettings.parse(t, finish=False)
    check_control(entry, path.control)
    t.finish()
    return SolverConfig(options, path, entry.name, tables[entry.name])
