"""Case files: TOML read into validated dataclasses.

This module is the one place that owns every default of a case file; docs/case_file.md lists
them. Lengths are in mm, area fractions are plain numbers in (0, 1). Every invalid value raises
:class:`CaseError` with a one-line message naming the field (``[section] key``) and its range.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from .errors import CaseError
from .mechanics.loading import LOADINGS, PLATENS, Loading
from .mechanics.params import FacetParams, parse_params
from .tomltable import Table, load_toml


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class Specimen:
    """Rectangular specimen: width along x, height along y (loading axis), mm."""

    width: float
    height: float


@dataclass(frozen=True)
class Distribution:
    """A shifted-gamma random variable y >= 1 (eq 5-10): mean and std of y; std = 0 is fixed."""

    mean: float
    std: float


@dataclass(frozen=True)
class Grading:
    """Passing fractions (by mass, 0..1) at increasing sieve sizes (mm), d_min..d_max."""

    sieves: tuple[float, ...]
    passing: tuple[float, ...]
    kind: str = "table"          # "fuller" or "table"
    fuller_exponent: float | None = None


@dataclass(frozen=True)
class Enlargement:
    """Growth of each particle's diameters before placement, to keep a mortar layer.

    ``absolute``: ``value`` mm added to each diameter (so two particles keep >= value mm of
    mortar between them); ``relative``: diameters multiplied by (1 + value).
    """

    kind: str
    value: float

    def apply(self, semi_axis):
        if self.kind == "absolute":
            return semi_axis + 0.5 * self.value
        return semi_axis * (1.0 + self.value)


@dataclass(frozen=True)
class Aggregates:
    d_min: float
    d_max: float
    fraction: float
    grading: Grading
    elongation: Distribution
    exponent: Distribution
    enlargement: Enlargement
    boundary_points: int = 200
    max_tries: int = 20000


@dataclass(frozen=True)
class Tessellation:
    """method: "grid" (the paper's, section 4) or "classic" (Delaunay cells, section 2).

    spacing: grid spacing h in mm (None: chosen from the scene, see default_spacing);
    knee_tolerance: mm (None: = spacing) before a facet bends; straight_facets: the paper's
    single straight segment per facet, no knees.
    """

    method: str = "grid"
    spacing: float | None = None
    knee_tolerance: float | None = None
    straight_facets: bool = False


@dataclass(frozen=True)
class Material:
    """Facet parameters (Table 1 defaults), law: "ldpm" | "elastic", and the volumetric strain
    form: "paper" ((A - A0)/A0, eq 36) | "mean_normal" ((A - A0)/(2 A0))."""

    params: FacetParams = field(default_factory=FacetParams)
    law: str = "ldpm"
    volumetric: str = "paper"


@dataclass(frozen=True)
class LoadingCase:
    """The case file's [loading]: kind compression | tension, platens frictionless | bonded,
    displacement: magnitude of the top platen's final displacement (mm, > 0)."""

    kind: str
    platens: str
    displacement: float

    def loading(self) -> Loading:
        return Loading(self.kind, self.platens)


@dataclass(frozen=True)
class SolverConfig:
    """petsc_options: PETSc options under the prefix ldpm_ (e.g. ksp_type = "cg"); the path
    following of nonlinear runs (docs/solvers.md): control, arc_length, newton,
    initial_strain_step, max_steps, stop_post_peak, max_axial_strain, max_lateral_strain
    (targets: a run that reaches one is complete), max_wall_time (s);
    softening ("implicit", or "explicit": the tensile history held within each step) and
    explicit_tolerance (residual the held history may leave, x the peak force) and
    extrapolate (the held maxima extrapolated from the last step's growth, IMPL-EX);
    relaxation_steps (0: off; else where the control gives up, at most this many damped
    steps at a fixed platen displacement, reported as a jump) and relaxation_viscosity;
    scheme ("newton", or "implex": one linear solve per step, solvers/implex.py) with
    implex_tolerance (the out-of-balance force a step may leave unmarked, x the peak force)
    and implex_target (the step length aims at this one; implex_softening_target past the
    peak, below 0.9 x it) and implex_balance (the out-of-balance measure: "dofs", or
    "forces": the cells' moments over their radii of gyration; implex_softening_balance on
    the softening branch) and implex_mark_openings (a step across the law's jump at an
    opening crack marked), or "explicit_dynamics" (central
    difference, solvers/explicit_dynamics.py) with damping (zeta at the first axial mode)
    and periods_per_permil (axial periods per 1e-3 of platen strain: the loading rate)."""

    petsc_options: dict = field(default_factory=dict)
    control: str = "dissipation"
    arc_length: str = "cylindrical"
    newton: str = "full"
    initial_strain_step: float = 2e-5
    max_steps: int = 3000
    stop_post_peak: float = 0.2
    max_axial_strain: float = 0.02
    max_lateral_strain: float = 1.0
    max_wall_time: float = float("inf")
    softening: str = "implicit"
    explicit_tolerance: float = 0.005
    extrapolate: bool = True
    relaxation_steps: int = 0
    relaxation_viscosity: float = 0.1
    scheme: str = "newton"
    implex_tolerance: float = 0.01
    implex_target: float = 0.002
    implex_softening_target: float = 0.008
    implex_balance: str = "dofs"
    implex_softening_balance: str = "forces"
    implex_mark_openings: bool = True
    damping: float = 0.01
    periods_per_permil: float = 15.0


@dataclass(frozen=True)
class Case:
    name: str
    seed: int
    specimen: Specimen
    aggregates: Aggregates
    tessellation: Tessellation = field(default_factory=Tessellation)
    material: Material = field(default_factory=Material)
    loading: LoadingCase | None = None
    solver: SolverConfig = field(default_factory=SolverConfig)
    source: Path | None = field(default=None, compare=False)
    data: dict | None = field(default=None, compare=False, repr=False)   # the mapping read

    @classmethod
    def load(cls, path: str | Path, overrides: dict | None = None) -> Case:
        """A case file, validated, with ``overrides`` (dotted keys: {"specimen.width": 40.0})
        applied first and checked exactly as the file is (one-line CaseErrors)."""
        path = Path(path)
        data = apply_overrides(load_toml(path, "case file"), overrides)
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
        solver; not the wall-time cap, a safety stop). Cached outputs are reused only
        when it matches."""
        parts = {"seed": self.seed, "specimen": self.specimen, "aggregates": self.aggregates}
        if stage in ("lattice", "run"):
            parts["tessellation"] = self.tessellation
            parts["spacing_mm"] = self.spacing()
        if stage == "run":
            parts.update(material=self.material, loading=self.loading,
                         solver=replace(self.solver, max_wall_time=0.0))
        text = json.dumps(_plain(parts), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def require_loading(self) -> LoadingCase:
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


# --------------------------------------------------------------------------- defaults
MAX_SIZE_RATIO = 1000.0          # d_max / d_min of a grading
DEFAULTS = {
    "fuller_exponent": 0.5,      # Fuller curve P = (D/D_max)^0.5 by mass
    "sieve_ratio": math.sqrt(2.0),  # default sieve series: geometric, ratio ~ sqrt(2)
    "elongation": (1.0, 0.0),    # b/a: mean, std (circles)
    "exponent": (2.0, 0.0),      # m: mean, std (ellipses)
    "enlargement": ("absolute", 1.0),  # mm added to each diameter
    "boundary_points": 200,      # the paper's number of overlap-test points per particle
    "max_tries": 20000,          # random positions tried per particle before giving up
}


# --------------------------------------------------------------------------- readers
def read_case(path: str | Path, overrides: dict | None = None) -> Case:
    """Read and validate a case file; raises CaseError on any problem."""
    return Case.load(path, overrides)


def apply_overrides(data: dict, overrides: dict | None) -> dict:
    """A copy of ``data`` with each dotted key of ``overrides`` set ("solver.control")."""
    out = copy.deepcopy(data)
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
        table[parts[-1]] = copy.deepcopy(value)
    return out


def _plain(obj):
    """Dataclasses, tuples and floats as JSON-ready values (a stable text to hash)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.compare}
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    return obj


def parse_case(data: dict, default_name: str = "case") -> Case:
    root = Table(data, "")
    name = root.get("name", str, default_name)
    seed = root.integer("seed", lo=0)
    spec = root.table("specimen", required=True)
    specimen = Specimen(spec.number("width", lo=0, lo_open=True, unit="mm"),
                        spec.number("height", lo=0, lo_open=True, unit="mm"))
    spec.finish()
    aggregates = _parse_aggregates(root.table("aggregates", required=True), specimen)
    tess = _parse_tessellation(root.table("tessellation"), aggregates, specimen)
    material = _parse_material(root.table("material"))
    loading = _parse_loading(root.table("loading")) if "loading" in data else None
    root.used.add("loading")
    solver = _parse_solver(root.table("solver"))
    root.finish()
    return Case(name, seed, specimen, aggregates, tess, material, loading, solver, data=data)


def _parse_material(t: Table) -> Material:
    law = t.choice("law", ("ldpm", "elastic"), "ldpm")
    volumetric = t.choice("volumetric", ("paper", "mean_normal"), "paper")
    rest = {k: v for k, v in t.data.items() if k not in ("law", "volumetric")}
    return Material(parse_params(rest), law, volumetric)


def _parse_loading(t: Table) -> LoadingCase:
    kind = t.choice("kind", LOADINGS)
    platens = t.choice("platens", PLATENS, "frictionless")
    displacement = t.number("displacement", 0.0, lo=0.0, unit="mm")
    t.finish()
    return LoadingCase(kind, platens, displacement)


def _parse_solver(t: Table) -> SolverConfig:
    opts = t.get("petsc_options", dict, {})
    out = {}
    for key, value in opts.items():
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise CaseError(f"[solver.petsc_options] {key}: must be a string or number")
        out[str(key).lstrip("-")] = str(value)
    d = SolverConfig()
    cfg = SolverConfig(
        out,
        t.choice("control", ("displacement", "arc_length", "indirect", "dissipation",
                             "dissipation_secant"), d.control),
        t.choice("arc_length", ("cylindrical", "spherical"), d.arc_length),
        t.choice("newton", ("full", "modified", "secant"), d.newton),
        t.number("initial_strain_step", d.initial_strain_step, lo=0.0, hi=1e-2, lo_open=True),
        t.integer("max_steps", d.max_steps, lo=1, hi=10**6),
        t.number("stop_post_peak", d.stop_post_peak, lo=0.0, hi=1.0, hi_open=True),
        t.number("max_axial_strain", d.max_axial_strain, lo=0.0, hi=1.0, lo_open=True),
        t.number("max_lateral_strain", d.max_lateral_strain, lo=0.0, hi=1.0, lo_open=True),
        t.number("max_wall_time", None, lo=0.0, lo_open=True, unit="s") or d.max_wall_time,
        t.choice("softening", ("implicit", "explicit"), d.softening),
        t.number("explicit_tolerance", d.explicit_tolerance, lo=0.0, hi=1.0, lo_open=True),
        t.get("extrapolate", bool, d.extrapolate),
        t.integer("relaxation_steps", d.relaxation_steps, lo=0, hi=10**5),
        t.number("relaxation_viscosity", d.relaxation_viscosity, lo=0.0, hi=100.0,
                 lo_open=True),
        t.choice("scheme", ("newton", "implex", "explicit_dynamics"), d.scheme),
        t.number("implex_tolerance", d.implex_tolerance, lo=0.0, hi=0.5, lo_open=True),
        t.number("implex_target", d.implex_target, lo=0.0, hi=0.5, lo_open=True),
        t.number("implex_softening_target", d.implex_softening_target, lo=0.0, hi=0.5,
                 lo_open=True),
        t.choice("implex_balance", ("dofs", "forces"), d.implex_balance),
        t.choice("implex_softening_balance", ("dofs", "forces"), d.implex_softening_balance),
        t.get("implex_mark_openings", bool, d.implex_mark_openings),
        t.number("damping", d.damping, lo=0.0, hi=1.0),
        t.number("periods_per_permil", d.periods_per_permil, lo=1.0, hi=1e4))
    for key in ("implex_target", "implex_softening_target"):
        if getattr(cfg, key) > cfg.implex_tolerance:
            raise CaseError(f"[solver] {key} = {getattr(cfg, key)}: must be <= "
                            f"implex_tolerance = {cfg.implex_tolerance}")
    if cfg.scheme == "implex" and cfg.control not in ("displacement", "indirect"):
        raise CaseError(f"[solver] control = {cfg.control!r}: scheme = 'implex' needs "
                        "'displacement' or 'indirect'")
    t.finish()
    return cfg


def _parse_tessellation(t: Table, agg: Aggregates, specimen: Specimen) -> Tessellation:
    method = t.choice("method", ("grid", "classic"), "grid")
    limit = min(specimen.width, specimen.height) / 4.0
    spacing = t.number("spacing", None, lo=0.0, hi=limit, lo_open=True, unit="mm")
    knee = t.number("knee_tolerance", None, lo=0.0, lo_open=True, unit="mm")
    straight = t.get("straight_facets", bool, False)
    t.finish()
    return Tessellation(method, spacing, knee, straight)


def _parse_aggregates(t: Table, specimen: Specimen) -> Aggregates:
    d_min = t.number("d_min", lo=0, lo_open=True, unit="mm")
    d_max = t.number("d_max", lo=0, lo_open=True, unit="mm")
    if d_min >= d_max:
        raise CaseError(f"[aggregates] d_min = {d_min}: must be < d_max = {d_max} mm")
    if d_max / d_min > MAX_SIZE_RATIO:
        raise CaseError(f"[aggregates] d_min = {d_min}: must be >= d_max / {MAX_SIZE_RATIO:g} "
                        f"= {d_max / MAX_SIZE_RATIO:g} mm (a grading over more than three "
                        "decades)")
    if d_max > min(specimen.width, specimen.height):
        raise CaseError(f"[aggregates] d_max = {d_max}: must be <= the smaller specimen side "
                        f"{min(specimen.width, specimen.height)} mm")
    fraction = t.number("fraction", lo=0, hi=0.9, lo_open=True, hi_open=True)
    grading = _parse_grading(t, d_min, d_max)
    elongation = _parse_distribution(t.table("elongation"), DEFAULTS["elongation"], "b/a")
    exponent = _parse_distribution(t.table("exponent"), DEFAULTS["exponent"], "m")
    enlargement = _parse_enlargement(t)
    boundary_points = t.integer("boundary_points", DEFAULTS["boundary_points"], lo=8,
                                hi=100000)
    max_tries = t.integer("max_tries", DEFAULTS["max_tries"], lo=1, hi=10**6)
    t.finish()
    return Aggregates(d_min, d_max, fraction, grading, elongation, exponent, enlargement,
                      boundary_points, max_tries)


def _parse_grading(t: Table, d_min: float, d_max: float) -> Grading:
    raw = t.get("grading", (str, dict), "fuller")
    if isinstance(raw, str):
        if raw != "fuller":
            raise CaseError(f"[aggregates] grading = {raw!r}: must be 'fuller' or a table "
                            "with sieves and passing")
        n = t.number("fuller_exponent", DEFAULTS["fuller_exponent"], lo=0, hi=2, lo_open=True)
        sieves = _parse_sieves(t, d_min, d_max)
        passing = tuple((d / d_max) ** n for d in sieves)
        return Grading(sieves, passing, "fuller", n)
    g = Table(raw, "aggregates.grading")
    sieves = tuple(_float_list(g, "sieves"))
    passing = tuple(_float_list(g, "passing"))
    g.finish()
    if len(sieves) != len(passing) or len(sieves) < 2:
        raise CaseError("[aggregates.grading] sieves, passing: need equal lengths >= 2")
    if any(b <= a for a, b in zip(sieves, sieves[1:])):
        raise CaseError("[aggregates.grading] sieves: must be strictly increasing (mm)")
    if any(b < a for a, b in zip(passing, passing[1:])) or passing[-1] <= passing[0]:
        raise CaseError("[aggregates.grading] passing: must be non-decreasing and not constant")
    if any(p < 0 or p > 1 for p in passing):
        raise CaseError("[aggregates.grading] passing: fractions must be in [0, 1]")
    if abs(sieves[0] - d_min) > 1e-9 or abs(sieves[-1] - d_max) > 1e-9:
        raise CaseError(f"[aggregates.grading] sieves: must start at d_min = {d_min} and end "
                        f"at d_max = {d_max} mm")
    return Grading(sieves, passing, "table", None)


def _parse_sieves(t: Table, d_min: float, d_max: float) -> tuple[float, ...]:
    if "sieves" in t.data:
        sieves = tuple(_float_list(t, "sieves"))
        if (len(sieves) < 2 or any(b <= a for a, b in zip(sieves, sieves[1:]))
                or abs(sieves[0] - d_min) > 1e-9 or abs(sieves[-1] - d_max) > 1e-9):
            raise CaseError(f"[aggregates] sieves: must increase strictly from d_min = {d_min} "
                            f"to d_max = {d_max} mm")
        return sieves
    t.used.add("sieves")
    n = max(1, math.ceil(math.log(d_max / d_min) / math.log(DEFAULTS["sieve_ratio"]) - 1e-9))
    return tuple(d_min * (d_max / d_min) ** (k / n) for k in range(n + 1))


def _float_list(t: Table, key: str) -> list[float]:
    values = t.get(key, list)
    if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                             for v in values):
        raise CaseError(f"{t.name(key)}: must be a non-empty array of numbers")
    return [float(v) for v in values]


def _parse_distribution(t: Table, default: tuple[float, float], what: str) -> Distribution:
    mean = t.number("mean", default[0], lo=1.0, unit=f"({what} >= 1)")
    std = t.number("std", default[1], lo=0.0)
    if std > 0 and mean == 1.0:
        raise CaseError(f"{t.name('mean')} = 1.0: must be > 1 when std > 0 ({what} >= 1 "
                        "leaves no room to scatter below the mean)")
    t.finish()
    return Distribution(mean, std)


def _parse_enlargement(t: Table) -> Enlargement:
    e = t.table("enlargement")
    if not e.data:
        return Enlargement(*DEFAULTS["enlargement"])
    kinds = [k for k in ("absolute", "relative") if k in e.data]
    if len(kinds) != 1:
        raise CaseError("[aggregates.enlargement]: give exactly one of absolute (mm added to "
                        "each diameter) or relative (fraction of the diameter)")
    kind = kinds[0]
    value = e.number(kind, lo=0.0, hi=None if kind == "absolute" else 1.0,
                     unit="mm" if kind == "absolute" else "")
    e.finish()
    return Enlargement(kind, value)
