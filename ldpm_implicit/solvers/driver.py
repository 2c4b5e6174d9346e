"""The quasi-static step driver: load steps, adaptive step length, control switching, energy.

``follow_path`` picks the step scheme (``PathSettings.scheme``); each is one module behind the
step interface and loop of stepping.py: ``newton`` (newton_path.py, described here),
``implex`` (implex.py), ``explicit_dynamics`` (explicit_dynamics.py).

Start: one elastic solve gives the platen displacement at which the first facet reaches its
strength (the "first event"); the first step goes exactly there, so no step skips the onset of
softening. Then the chosen control runs: ``arc_length`` and ``indirect`` at once (their first
step length = what the initial displacement step would have been in their unit);
``dissipation`` once the structure dissipates (Verhoosel et al. 2009): while the dissipation
constraint is blind (tangent and secant still alike), a step is taken in displacement control.

The facet state is committed only at converged steps. Step length: x ``grow`` after a step of
at most ``easy_iterations`` iterations (2 x that while the step is shorter than the control's
first step), halved after a failed attempt (at most ``max_cuts`` in a
row, never below ``min_step`` x the control's first step), and a step in which more than
``max_new_cracks`` of the points start to soften is cut too. With explicit softening
(NewtonSettings.softening) the step is solved with the tensile history held (extrapolated
from the last step, ``extrapolate``) and the full law committed after it; the step is halved
while the residual that leaves exceeds ``explicit_tolerance`` and halving reduces it. Where
the control gives up and ``relaxation_steps`` > 0, the platen is held and the structure
relaxes through damped steps (a reported jump, the damping's work kept as ``viscous``; across
a jump of the law, one linearly implicit step) until it is in equilibrium again.
The run stops with a stated reason and keeps every converged step.

Energy per converged step: solvers/energy.py.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..mechanics.facet_law import TensionConstants, facet_response, sigma_0
from .explicit_dynamics import DynamicsSettings
from .implex import ImplexSettings
from .newton import NewtonSettings
from .newton_path import CONTROLS, NEWTON_LOOP, NewtonScheme  # noqa: F401 (re-exported)
from .static import System
from .stepping import restore, run_steps


@dataclass(frozen=True)
class PathSettings:
    """How a run follows the load path (units: mm, N/mm; steps in the control's unit)."""

    control: str = "dissipation"
    arc_length: str = "cylindrical"        # or "spherical" (psi set from the first step)
    initial_strain_step: float = 2e-5      # axial strain of a displacement step at the start
    grow: float = 1.5
    easy_iterations: int = 6
    max_growth: float = 30.0               # step <= this x the control's first step
    max_cuts: int = 10
    min_step: float = 1e-4                 # stop when the step is below this x the first
    max_steps: int = 3000
    stop_post_peak: float = 0.2            # stop below this fraction of the peak (0: never)
    max_axial_strain: float = 0.02
    max_lateral_strain: float = 1.0        # stop at this lateral strain (a target, as above)
    max_wall_time: float = float("inf")    # s: stop (keeping every step) after this long
    jump_fraction: float = 0.25            # a drop of the load > this x peak in one step
    blind_ratio: float = 1e-3              # dissipation constraint blind below this
    max_new_cracks: float = 0.005          # fraction of points (>= 2) newly softening a step
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    fallback: bool = True                  # retry a failed full-Newton step with secants
    explicit_tolerance: float = 0.005      # explicit softening: residual left / peak force
    relaxation_steps: int = 0              # > 0: where the control fails, relax (see above)
    relaxation_viscosity: float = 0.1      # x C (facet stiffness) per step's strain increment
    extrapolate: bool = True               # explicit softening: held maxima extrapolated
    scheme: str = "newton"                 # "implex", "explicit_dynamics": their modules
    implex: ImplexSettings = field(default_factory=ImplexSettings)
    dynamics: DynamicsSettings = field(default_factory=DynamicsSettings)


@dataclass
class StepRecord:
    step: int
    force: float            # platen force P (N/mm), positive in the loading direction
    displacement: float     # platen displacement (mm), positive in the loading direction
    gauge: float            # the lateral (or control) gauge (mm)
    external_work: float
    internal_work: float
    elastic_energy: float
    dissipated_tension: float
    dissipated_compression: float
    iterations: int
    control: str
    step_length: float
    jump: bool = False
    viscous: float = 0.0    # work of the relaxation's damping so far (N mm per mm)
    out_of_balance: float = float("nan")   # ||f_int - lambda f_hat||_inf / peak force
    kinetic: float = 0.0    # kinetic energy (dynamic schemes), N mm per mm
    jump_work: float = 0.0  # out-of-balance work of the marked steps so far (IMPL-EX)
    step_error: float = float("nan")  # IMPL-EX: the step's own error, what its length is
    #                                   judged by past the peak (implex.ImplexScheme)
    corrected: bool = False  # IMPL-EX: kept at its full length by its corrections

    @property
    def dissipated(self) -> float:
        return self.dissipated_tension + self.dissipated_compression


@dataclass
class PathResult:
    records: list[StepRecord]
    stop_reason: str
    failures: list[tuple[int, str]]
    iterations: int
    factorizations: int
    wall_time_s: float
    q: np.ndarray
    loose_steps: int = 0       # steps accepted on the loose tolerance
    complete: bool = True      # False: stopped by a safety limit (wall time) or a failure
    evaluations: int = 0       # full-law evaluations (IMPL-EX)

    @property
    def peak_force(self) -> float:
        return max((r.force for r in self.records), default=0.0)


def follow_path(system: System, settings: PathSettings, height: float, width: float,
                gauge: np.ndarray | None = None, lateral: np.ndarray | None = None,
                on_step: Callable | None = None, masses: np.ndarray | None = None,
                on_checkpoint: Callable | None = None, resume: dict | None = None
                ) -> PathResult:
    """Trace the load path of ``system`` (top platen loaded by a force, see controls.py).

    gauge: DOF combination for indirect control; lateral: the gauge reported each step
    (default: the control gauge). on_step(record, q, state) runs after each converged step.
    masses: lumped masses per DOF (explicit dynamics). on_checkpoint(loop) runs at the end
    of each step with the loop's state (a dict a checkpoint pickles); ``resume``: such a
    dict, the run continues from it exactly as it would have without the stop."""
    if resume is not None and system.assembler.size > 1:
        raise ValueError("a run on several MPI ranks cannot be resumed (rank-local state)")
    if settings.scheme == "explicit_dynamics":
        from .explicit_dynamics import explicit_path

        return explicit_path(system, settings, height, width, gauge, lateral, on_step, masses,
                             on_checkpoint, resume)
    if settings.scheme == "implex":
        from .implex import implex_path

        return implex_path(system, settings, height, width, gauge, lateral, on_step,
                           on_checkpoint, resume, masses)
    scheme = NewtonScheme(system, settings, height, width, gauge, lateral)
    if resume is not None:
        restore(scheme, resume)
        scheme.resumed()
    return run_steps(scheme, settings, height, width, on_step, on_checkpoint)


def target_reached(settings: PathSettings, lam: float, peak: float, passed_peak: bool,
                   displacement: float, height: float, lateral_strain: float = 0.0
                   ) -> str | None:
    """The stop reason if a run has reached one of its targets (the post-peak fraction, the
    axial or the lateral strain), else None: the stops every scheme shares."""
    if passed_peak and settings.stop_post_peak > 0 and lam <= settings.stop_post_peak * peak:
        return f"post-peak target reached ({settings.stop_post_peak:.0%} of the peak)"
    if abs(displacement) / height >= settings.max_axial_strain:
        return f"maximum axial strain {settings.max_axial_strain} reached"
    if abs(lateral_strain) >= settings.max_lateral_strain:
        return f"maximum lateral strain {settings.max_lateral_strain} reached"
    return None


def out_of_time(settings: PathSettings, t_start: float) -> str | None:
    """The stop reason of the wall-time safety stop (a run so stopped is incomplete)."""
    if time.perf_counter() - t_start > settings.max_wall_time:
        return f"wall-time limit {settings.max_wall_time:g} s reached (incomplete)"
    return None


def _first_event(system: System, dq_unit, free, n_dofs) -> float:
    """Platen displacement (mm) at which the first facet reaches its strength, elastically:
    tension sigma / sigma_0(omega), compression |sigma_N| / sigma_c0, shear |sigma_T| / sigma_s.
    """
    model = system.model
    q = np.zeros(n_dofs)
    q[free] = dq_unit
    eN, eT, eV = system.assembler.strains(q)
    p = model.params
    pts = system.points
    const = TensionConstants(model.const.sigma_t[pts], model.const.H_t[pts])
    el = facet_response(p, const, eN, eT, eV, system.state, tangent="none", elastic=True)
    inner = ~model.platen_point[pts]
    omega = np.arctan2(eN, np.sqrt(p.alpha) * np.abs(eT))
    s0, _ = sigma_0(p, const.sigma_t, omega)
    ratio = np.where(eN > 0, np.sqrt(el.sigma_N**2 + el.sigma_T**2 / p.alpha) / s0,
                     np.maximum(np.abs(el.sigma_N) / p.sigma_c0, np.abs(el.sigma_T) / p.sigma_s))
    r = float(np.max(ratio[inner], initial=0.0))
    r = -system.assembler.sum_over_ranks(-r, op="min")
    return (1.0 + 1e-9) / r if r > 0 else np.inf
