"""The inputs of generation and placement (stages 1-2): the specimen and its aggregates,
read from the case file's ``[specimen]`` and ``[aggregates]`` (lengths in mm, area fractions
plain numbers in (0, 1); one-line CaseErrors naming ``[section] key`` and the range)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from ..errors import CaseError
from ..tomltable import Table

SHAPES = ("rectangle", "disk")


@dataclass(frozen=True)
class Specimen:
    """The specimen, mm: a rectangle, width along x and height along y (the loading axis),
    or a disk (``shape = "disk"``) of diameter width = height centred at (D/2, D/2)."""

    width: float
    height: float
    shape: str = field(default="rectangle", metadata={"hash_default": True})

    @property
    def area(self) -> float:
        """mm^2: the section's area."""
        if self.shape == "disk":
            return math.pi * self.width**2 / 4.0
        return self.width * self.height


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


class SpecimenInputs(Protocol):
    """What generation reads of a case (config.Case is one)."""

    seed: int
    specimen: Specimen
    aggregates: Aggregates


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


def parse_specimen(t: Table) -> Specimen:
    shape = t.choice("shape", SHAPES, "rectangle")
    if shape == "disk":
        for key in ("width", "height"):
            if key in t.data:
                raise CaseError(f"{t.name(key)}: a disk has a diameter, not a {key}")
        d = t.number("diameter", lo=0, lo_open=True, unit="mm")
        specimen = Specimen(d, d, "disk")
    else:
        if "diameter" in t.data:
            raise CaseError(f"{t.name('diameter')}: only with shape = \"disk\"")
        specimen = Specimen(t.number("width", lo=0, lo_open=True, unit="mm"),
                            t.number("height", lo=0, lo_open=True, unit="mm"))
    t.finish()
    return specimen


def parse_aggregates(t: Table, specimen: Specimen) -> Aggregates:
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
