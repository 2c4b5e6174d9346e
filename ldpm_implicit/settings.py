"""Settings dataclasses that check themselves: each field's range, choices and unit written
once, beside its default, and used both to read a case file's table and to check a
hand-built instance (tests, benchmarks, scripts), with the same one-line CaseErrors.

    @dataclass(frozen=True)
    class Settings(Checked):
        SECTION: ClassVar[str] = "solver.implex"
        tolerance: float = setting(0.01, lo=0.0, hi=0.5, lo_open=True)

    Settings.parse(Table(data, "solver.implex"))      # a case file's table
    Settings(tolerance=2.0)                           # CaseError: [solver.implex] tolerance...

Every instance is checked as it is made (``Checked.__post_init__``; a subclass with checks
of its own calls it first). A field made with plain ``field``/a default (no ``setting``) is
internal: not read from a case file and not checked.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from .tomltable import Table


def setting(default: Any, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False, choices: tuple | None = None,
            unit: str = "", doc: str = "") -> Any:
    """A dataclass field that a case file may set, with its allowed values."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices,
            "unit": unit, "doc": doc}
    return dataclasses.field(default=default, metadata={"setting": meta})


def settable(cls) -> list[dataclasses.Field]:
    """The fields of ``cls`` that a case file may set."""
    return [f for f in dataclasses.fields(cls) if "setting" in f.metadata]


def _read(t: Table, f: dataclasses.Field, default: Any) -> Any:
    """One field from the table ``t`` by its type and allowed values (Table's messages)."""
    m = f.metadata["setting"]
    key = f.name
    if key not in t.data:
        t.used.add(key)
        return default
    if m["choices"] is not None:
        return t.choice(key, m["choices"], default)
    if isinstance(f.default, bool):
        return t.get(key, bool, default)
    if isinstance(f.default, int):
        return t.integer(key, default, lo=m["lo"], hi=m["hi"])
    if isinstance(f.default, float):
        value = t.number(key, default, lo=m["lo"], hi=m["hi"], lo_open=m["lo_open"],
                         hi_open=m["hi_open"], unit=m["unit"])
        return float(value)
    return t.get(key, type(f.default), default)


def check(obj) -> None:
    """Every settable field of the dataclass instance ``obj`` within its allowed values, else
    a one-line CaseError naming ``[SECTION] field``."""
    section = getattr(obj, "SECTION", type(obj).__name__)
    for f in settable(type(obj)):
        value = getattr(obj, f.name)
        if type(value) is type(f.default) and value == f.default:
            continue                     # a default is valid by construction (inf, None)
        if isinstance(f.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        _read(Table({f.name: value}, section), f, None)


class Checked:
    """A frozen settings dataclass read from its own case-file table (``SECTION``)."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self):
        check(self)

    @classmethod
    def parse(cls, t: Table, finish: bool = True, **given: Any):
        """The settings of table ``t`` (with ``finish``, its other keys refused: false where
        the table holds other sections' keys too); ``given``: fields not read from it."""
        values = {f.name: _read(t, f, f.default) for f in settable(cls) if f.name not in given}
        if finish:
            t.finish()
        return cls(**values, **given)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in settable(cls))
