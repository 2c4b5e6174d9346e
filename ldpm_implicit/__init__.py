"""ldpm_implicit: an implicit, quasi-static 2D Lattice Discrete Particle Model of concrete.

Pipeline (each stage a function over numpy arrays with dataclasses in and out):
geometry (aggregates, placement) -> tessellation -> mechanics -> solvers -> io/cases.
The public API (docs/api.md): Case, generate, tessellate, run, study, Result, StudyResult,
CaseError.

The names are imported when first used (PEP 562): ``import ldpm_implicit.cli`` stays light,
so the ``ldpm`` command takes its signals before numpy and PETSc are loaded.
"""

from __future__ import annotations

from importlib import import_module

_WHERE = {"Case": "config", "CaseError": "errors", "Result": "api", "generate": "api",
          "run": "api", "tessellate": "api", "StudyResult": "studies", "study": "studies"}
__all__ = sorted(_WHERE)
__version__ = "0.1.0"


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'ldpm_implicit' has no attribute {name!r}")
    value = getattr(import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value           # looked up once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])
