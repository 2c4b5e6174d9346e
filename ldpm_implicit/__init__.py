"""ldpm_implicit: an implicit, quasi-static 2D Lattice Discrete Particle Model of concrete.

Pipeline (each stage a function over numpy arrays with dataclasses in and out):
geometry (aggregates, placement) -> tessellation -> mechanics -> solvers -> io/cases.
"""

from .errors import CaseError

__all__ = ["CaseError"]
__version__ = "0.1.0"
