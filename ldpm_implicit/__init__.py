"""ldpm_implicit: an implicit, quasi-static 2D Lattice Discrete Particle Model of concrete.

Pipeline (each stage a function over numpy arrays with dataclasses in and out):
geometry (aggregates, placement) -> tessellation -> mechanics -> solvers -> io/cases.
The public API (docs/api.md): Case, generate, tessellate, run, study, Result, StudyResult,
CaseError.
"""

from .api import Result, generate, run, tessellate
from .config import Case
from .errors import CaseError
from .study import StudyResult, study

__all__ = ["Case", "CaseError", "Result", "StudyResult", "generate", "run", "study",
           "tessellate"]
__version__ = "0.1.0"
