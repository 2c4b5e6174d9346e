"""Print docs/case_file.md's rows of the [solver] keys and of each registered scheme's
[solver.<scheme>] table, from the Settings dataclasses themselves (defaults, ranges, docs).

Run: .venv/bin/python scripts/case_file_tables.py
"""

from __future__ import annotations

import math

from ldpm_implicit.settings import settable
from ldpm_implicit.solvers.driver import SCHEMES
from ldpm_implicit.solvers.path import PathSettings


def _range(f) -> str:
    m = f.metadata["setting"]
    if m["choices"]:
        return ", ".join(m["choices"])
    if isinstance(f.default, bool):
        return "true, false"
    lo, hi = m["lo"], m["hi"]
    left = "(" if m["lo_open"] or lo is None else "["
    right = ")" if m["hi_open"] or hi is None else "]"
    return (f"{left}{'-inf' if lo is None else format(lo, 'g')}, "
            f"{'inf' if hi is None else format(hi, 'g')}{right}")


def _default(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isinf(value):
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def rows(cls) -> list[str]:
    out = []
    for f in settable(cls):
        m = f.metadata["setting"]
        out.append(f"| `[{cls.SECTION}] {f.name}` | {m['unit'] or '–'} | "
                   f"{_default(f.default)} | {_range(f)} | {m['doc']} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows(PathSettings)))
    for entry in SCHEMES.values():
        print("\n".join(rows(entry.settings)))
