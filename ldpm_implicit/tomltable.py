"""Reading TOML tables with types, ranges and unknown-key detection (one-line CaseErrors)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from .errors import CaseError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def load_toml(path: str | Path, what: str = "case file") -> dict:
    """A TOML file as a dict; a missing or malformed file is a one-line CaseError."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise CaseError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise CaseError(f"{path}: is a directory, not a {what}") from None
    except UnicodeDecodeError:
        raise CaseError(f"{path}: not a text file in UTF-8 (a {what} is TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise CaseError(f"{path}: nested too deep to be a {what}") from None
    except OSError as exc:
        raise CaseError(f"{path}: cannot read the {what} ({exc.strerror})") from None

_MISSING = object()


class Table:
    """A TOML table being read: typed access, range checks, and unknown-key detection."""

    def __init__(self, data: dict, path: str):
        if not isinstance(data, dict):
            raise CaseError(f"{path or 'case'}: must be a table")
        self.data, self.path, self.used = data, path, set()

    def name(self, key: str) -> str:
        return f"[{self.path}] {key}" if self.path else key

    def get(self, key: str, kind: type | tuple, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise CaseError(f"{self.name(key)}: required but missing")
            return default
        value = self.data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            try:
                value = float(value)
            except OverflowError:
                raise CaseError(f"{self.name(key)}: {str(value)[:12]}... is too large for a "
                                "number") from None
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if isinstance(value, bool) and bool not in kinds:
            raise CaseError(f"{self.name(key)}: expected {_kind_name(kind)}, got a boolean")
        if not isinstance(value, kinds):
            raise CaseError(
                f"{self.name(key)}: expected {_kind_name(kind)}, got {type(value).__name__}"
            )
        return value

    def number(self, key: str, default: Any = _MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
               unit: str = "") -> float:
        """A float in [lo, hi] (or open ends); the message states the range and the unit."""
        value = self.get(key, float, default)
        if value is None:
            return value
        if not math.isfinite(value):
            raise CaseError(f"{self.name(key)} = {value}: must be finite")
        bad = (lo is not None and (value < lo or (lo_open and value == lo))) or (
            hi is not None and (value > hi or (hi_open and value == hi)))
        if bad:
            raise CaseError(f"{self.name(key)} = {value}: must be in "
                            f"{_range_text(lo, hi, lo_open, hi_open)}{' ' + unit if unit else ''}")
        return value

    def integer(self, key: str, default: Any = _MISSING, *, lo: int | None = None,
                hi: int | None = None) -> int:
        value = self.get(key, int, default)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise CaseError(f"{self.name(key)} = {value}: must be an integer in "
                            f"{_range_text(lo, hi, False, False)}")
        return value

    def choice(self, key: str, options: tuple[str, ...], default: Any = _MISSING) -> str:
        value = self.get(key, str, default)
        if value not in options:
            raise CaseError(f"{self.name(key)} = {value!r}: must be one of "
                            + ", ".join(repr(o) for o in options))
        return value

    def table(self, key: str, required: bool = False) -> Table:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise CaseError(f"[{self._sub(key)}]: required section missing")
            return Table({}, self._sub(key))
        return Table(self.data[key], self._sub(key))

    def _sub(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise CaseError(f"{self.name(unknown[0])}: unknown key (allowed: "
                            + ", ".join(sorted(self.used)) + ")")


def _kind_name(kind: type | tuple) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {float: "a number", int: "an integer", str: "a string", list: "an array",
             dict: "a table", bool: "true/false"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _range_text(lo, hi, lo_open, hi_open) -> str:
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"
