"""The exceptions the CLI turns into its exit codes (README): a user's mistake (CaseError,
OptionsError: one line, exit 2) and a failed solve (SolverError: exit 3). Kept free of
heavy imports: the CLI imports this before it takes its signals' handlers."""

import warnings


class CaseError(ValueError):
    """Invalid input: the message names the field and the allowed range."""


class SolverError(RuntimeError):
    """A solve failed (singular system, divergence, an inaccurate answer); the message says
    why and names the KSP/PC."""


class OptionsError(SolverError):
    """A PETSc option that names no known KSP/PC type, or that nothing reads: the user's
    input (the CLI: one line, exit code 2)."""


class StopSignal(KeyboardInterrupt):
    """SIGTERM or SIGINT taken as Ctrl-C (the CLI, a study's worker). A subclass, not
    KeyboardInterrupt itself: CPython (3.11) notes a plain KeyboardInterrupt that leaves any
    ``exec`` of a string (a dataclass's methods are made so, at import) and then ends a
    ``python -m`` process by SIGINT whatever its exit code; its check is on the exact type."""


class LdpmWarning(UserWarning):
    """A note on a run the API does not print (a finished run's files rewritten from its
    checkpoint, a folder that cannot be locked); ``ldpm`` prints each as one line."""


# each note said every time (the default shows one a source line, once per process)
warnings.filterwarnings("always", category=LdpmWarning)


def registered(registry: dict, key: str, field: str):
    """``registry[key]``, or a CaseError naming ``field`` (e.g. "[loading] kind") and the
    registered names."""
    if key not in registry:
        raise CaseError(f"{field} = {key!r}: must be one of "
                        + ", ".join(repr(k) for k in registry))
    return registry[key]
