"""The Newton scheme's settings, ``[solver.newton]``, and the constants of its step rules
(newton_path.py; what they do and where they were measured: docs/solvers.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..settings import Checked, setting
from .newton import NewtonSettings

WRONG_BRANCH_STEPS = 3      # elastic unloading steps in a row past the peak: a wrong branch
LOOSE_RUN = 5               # loose-tolerance steps in a row before a relaxation
FORCE_FLOOR = 1e-3          # x sigma_t x width: the smallest force scale of the balance checks
FALLBACK_ITERATIONS = 4     # x max_iterations: the secant retry of a step Newton failed
CRACK_CUTS = 3              # at most this many cuts for too many new cracks in one step
RESIDUAL_CUTS = 8           # ... and for the residual the held history leaves
CUT_HELPS = 0.8             # a cut that lowers that residual by 20 % or more helps
VISCOSITY_GROWTH = 4.0      # a failed relaxation step: this much more damping ...
VISCOSITY_MAX = 64.0        # ... up to this many x relaxation_viscosity
VISCOSITY_MIN = 1e-3        # x relaxation_viscosity: the least damping of a settling relaxation
NO_DISSIPATION = 1e-7       # x external work: a step dissipating less dissipates nothing
SHORT_STEP_EASY = 2         # below its first length a step is easy with twice easy_iterations
DISSIPATION_FIRST = 1e-3    # x secant energy at the first event: the first dissipation step
DISSIPATION_CAP = 0.05      # x the largest secant energy so far: the longest dissipation step


@dataclass(frozen=True)
class Settings(Checked):
    """The Newton scheme's ``[solver.newton]`` (steps in the control's unit, docs/solvers.md):
    the iterations (``method``, tolerances), the step length (grow after an easy step, halve
    after a failure), explicit softening and the relaxation where the control gives up."""

    SECTION: ClassVar[str] = "solver.newton"

    method: str = setting("full", choices=("full", "modified", "secant"),
                          doc="full: the consistent tangent each iteration; modified: the "
                              "step's first kept; secant: the secant facet stiffness")
    arc_length: str = setting("cylindrical", choices=("cylindrical", "spherical"),
                              doc="spherical: psi set from the first step")
    max_iterations: int = setting(30, lo=1, hi=10**4)
    tol_force: float = setting(1e-5, lo=0.0, hi=0.1, lo_open=True,
                               doc="residual x the largest platen force so far")
    tol_energy: float = setting(1e-12, lo=0.0, hi=0.1)
    tol_force_loose: float = setting(1e-3, lo=0.0, hi=0.1,
                                     doc="a stalled step's best iterate is accepted below it")
    line_search: int = setting(4, lo=0, hi=100, doc="halvings of a correction at most")
    stall_iterations: int = setting(0, lo=0, hi=10**4,
                                    doc="> 0: a step's iterations fail after this many "
                                        "without a new least residual, none within "
                                        "tol_force_loose")
    grow: float = setting(1.5, lo=1.0, hi=10.0, doc="x the step after an easy one")
    easy_iterations: int = setting(6, lo=1, hi=10**4)
    max_growth: float = setting(30.0, lo=1.0, hi=1e6, doc="step <= this x the first")
    max_cuts: int = setting(10, lo=0, hi=1000)
    min_step: float = setting(1e-4, lo=0.0, hi=1.0, lo_open=True,
                              doc="stop when the step is below this x the first")
    jump_fraction: float = setting(0.25, lo=0.0, hi=1.0, lo_open=True,
                                   doc="a drop of the load > this x the peak: a jump")
    blind_ratio: float = setting(1e-3, lo=0.0, hi=1.0,
                                 doc="dissipation control blind below this")
    max_new_cracks: float = setting(0.005, lo=0.0, hi=1.0,
                                    doc="fraction of points (>= 2) newly softening a step")
    fallback: bool = setting(True, doc="retry a failed full-Newton step with secants")
    softening: str = setting("implicit", choices=("implicit", "explicit"),
                             doc="explicit: the tensile history held within each step")
    explicit_tolerance: float = setting(0.005, lo=0.0, hi=1.0, lo_open=True,
                                        doc="residual the held history may leave / peak")
    extrapolate: bool = setting(True, doc="explicit softening: the held maxima "
                                          "extrapolated from the last step's growth")
    relaxation_steps: int = setting(0, lo=0, hi=10**5,
                                    doc="> 0: where the control gives up, relax")
    relaxation_viscosity: float = setting(0.1, lo=0.0, hi=100.0, lo_open=True,
                                          doc="x C (facet stiffness) per strain increment")

    @property
    def iteration(self) -> NewtonSettings:
        """The iterations' settings (newton.newton_step)."""
        return NewtonSettings(self.method, self.max_iterations, self.tol_force,
                              self.tol_energy, self.tol_force_loose, self.line_search,
                              self.softening, self.stall_iterations)
