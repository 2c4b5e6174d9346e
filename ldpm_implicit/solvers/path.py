"""What every step scheme shares: the path's settings (the case file's ``[solver]`` keys that
are no scheme's own), the record of an accepted step, a path's result, its targets and the
first event. The schemes import this module; it imports none of them."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..mechanics.facet_law import TensionConstants, facet_response, sigma_0
from ..settings import Checked, setting
from .controls import CONTROLS
from .static import System

# a load this far below the peak after it: past the peak (a 2 % dip can be noise)
PAST_PEAK = 0.98


@dataclass(frozen=True)
class PathSettings(Checked):
    """How a run follows the load path, whatever the step scheme (units: mm; steps in the
    control's unit). The targets (post-peak fraction, axial and lateral strain) end a run
    complete; ``max_steps`` and ``max_wall_time`` are safety stops that mark it incomplete."""

    SECTION: ClassVar[str] = "solver"

    control: str = setting("dissipation", choices=CONTROLS)
    initial_strain_step: float = setting(2e-5, lo=0.0, hi=1e-2, lo_open=True,
                                         doc="axial strain of a displacement step at the start")
    max_steps: int = setting(3000, lo=1, hi=10**6)
    stop_post_peak: float = setting(0.2, lo=0.0, hi=1.0, hi_open=True,
                                    doc="stop below this fraction of the peak (0: never)")
    max_axial_strain: float = setting(0.02, lo=0.0, hi=1.0, lo_open=True)
    max_lateral_strain: float = setting(1.0, lo=0.0, hi=1.0, lo_open=True,
                                        doc="stop at this gauge strain (a target)")
    max_wall_time: float = setting(float("inf"), lo=0.0, lo_open=True, unit="s",
                                   doc="stop (keeping every step) after this long")


@dataclass
class StepRecord:
    """An accepted step, as the schemes book it (keyword arguments)."""

    step: int
    force: float            # platen force P (N/mm), positive in the loading direction
    displacement: float     # platen displacement (mm), positive in the loading direction
    gauge: float            # the reported (or control) gauge (mm)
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
    evaluations: int = 0       # full-law evaluations (IMPL-EX, explicit dynamics)
    time_step: float | None = None   # s: the explicit scheme's time step

    @property
    def peak_force(self) -> float:
        return max((r.force for r in self.records), default=0.0)


@dataclass
class Peak:
    """The largest load so far and whether the path has passed it (a load below PAST_PEAK x
    it afterwards, once the peak is over ``floor``: dynamic noise before the load builds up
    is no peak). The step loop updates it after each accepted step; ``passed_before``: as
    it was before that update."""

    floor: float = -np.inf
    peak: float = 0.0
    passed: bool = False
    passed_before: bool = False

    def update(self, force: float) -> None:
        self.passed_before = self.passed
        self.peak = max(self.peak, force)
        self.passed = self.passed or (self.peak > self.floor and force < PAST_PEAK * self.peak)


def target_reached(settings: PathSettings, lam: float, peak: float, passed_peak: bool,
                   displacement: float, height: float, lateral_strain: float = 0.0
                   ) -> str | None:
    """The stop reason if a run has reached one of its targets (the post-peak fraction, the
    axial or the gauge strain), else None: the stops every scheme shares."""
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


def first_event(system: System, dq_unit, free, n_dofs) -> float:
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
    # (a hair past it, so that the first step's facet is on its boundary, not just inside)
    return (1.0 + 1e-9) / r if r > 0 else np.inf
