"""The step schemes' registry and ``follow_path``, the one entry to the load path.

A scheme is a plug-in: a module exporting ``NAME``, a frozen ``Settings`` dataclass that reads
and checks its own case-file table (``[solver.<NAME>]``, settings.Checked) and a class that
implements stepping.StepScheme, built as ``Scheme(problem, path, settings)`` from the
PathProblem, the shared PathSettings and its Settings. ``register_scheme`` adds one (the three
of the package are registered below; a test or a script can add its own):

- ``newton``: Newton-Raphson steps under a path-following control (newton_path.py);
- ``implex``: IMPL-EX steps, about one factorization each (implex.py);
- ``explicit_dynamics``: central difference with the cells' masses (explicit_dynamics.py).

Start of every implicit scheme: one elastic solve gives the platen displacement at which the
first facet reaches its strength (path.first_event); the first step goes exactly there. The
loop they share, with its targets and checkpoints: stepping.py. Energy: energy.py.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from types import ModuleType

from ..errors import CaseError, registered
from . import explicit_dynamics, implex, newton_path
from .path import PathResult, PathSettings
from .problem import PathProblem
from .stepping import restore, run_steps


@dataclass(frozen=True)
class SchemeEntry:
    """A registered scheme: its name, Settings class, scheme class and the controls it
    follows (None: it has none of its own, as explicit dynamics drives the platen)."""

    name: str
    settings: type
    scheme: type
    controls: tuple[str, ...] | None = None


SCHEMES: dict[str, SchemeEntry] = {}


def register_scheme(module: ModuleType | None = None, *, name: str | None = None,
                    settings: type | None = None, scheme: type | None = None,
                    controls: tuple[str, ...] | None = None) -> SchemeEntry:
    """Register a step scheme: a module with NAME, Settings, Scheme (and CONTROLS, if it
    follows only some), or the same given by keyword. Returns its entry."""
    if module is not None:
        name = name or module.NAME
        settings = settings or module.Settings
        scheme = scheme or module.Scheme
        controls = controls or getattr(module, "CONTROLS", None)
    if not (name and settings and scheme):
        raise ValueError("register_scheme: needs a name, a Settings class and a Scheme class")
    entry = SchemeEntry(name, settings, scheme, controls)
    SCHEMES[name] = entry
    return entry


def scheme_entry(name: str) -> SchemeEntry:
    """The scheme of ``[solver] scheme`` (a one-line CaseError if there is none)."""
    return registered(SCHEMES, name, "[solver] scheme")


def entry_of(settings) -> SchemeEntry:
    """The entry whose Settings class ``settings`` is an instance of."""
    for entry in SCHEMES.values():
        if type(settings) is entry.settings:
            return entry
    raise ValueError(f"{type(settings).__name__}: the settings of no registered scheme")


def check_control(entry: SchemeEntry, control: str) -> None:
    if entry.controls is not None and control not in entry.controls:
        raise CaseError(f"[solver] control = {control!r}: scheme = {entry.name!r} needs "
                        + " or ".join(repr(c) for c in entry.controls))


def follow_path(problem: PathProblem, settings: PathSettings | None = None,
                scheme: object | str = "newton", on_step: Callable | None = None,
                on_checkpoint: Callable | None = None, resume: dict | None = None
                ) -> PathResult:
    """Trace the load path of ``problem`` with ``scheme``: a registered name (its default
    settings) or a scheme's Settings instance. on_step(record, q, state) runs after each
    accepted step; on_checkpoint(loop) at the end of each step with the loop's state (a dict
    a checkpoint pickles); ``resume``: such a dict, from which the run continues exactly as
    it would have without the stop."""
    settings = settings or PathSettings()
    entry = scheme_entry(scheme) if isinstance(scheme, str) else entry_of(scheme)
    own = entry.settings() if isinstance(scheme, str) else scheme
    check_control(entry, settings.control)
    if settings.control == "cmod":      # the indirect control on the scene's gauge (the CMOD)
        settings = replace(settings, control="indirect")
    if resume is not None and problem.system.assembler.size > 1:
        raise ValueError("a run on several MPI ranks cannot be resumed (rank-local state)")
    stepper = entry.scheme(problem, settings, own)
    if resume is not None:
        restore(stepper, resume)
        if hasattr(stepper, "resumed"):
            stepper.resumed()
    return run_steps(stepper, settings, problem.height, problem.width, on_step, on_checkpoint)


for _module in (newton_path, implex, explicit_dynamics):
    register_scheme(_module)
