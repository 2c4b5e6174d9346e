"""Newton steps along the load path behind the step interface of stepping.py
(docs/solvers.md).

Start: one elastic solve gives the platen displacement at which the first facet reaches its
strength (path.first_event); the first step goes exactly there, so no step skips the onset of
softening. Then the chosen control runs: ``arc_length`` and ``indirect`` at once (their first
step length = what the initial displacement step would have been in their unit);
``dissipation`` once the structure dissipates (Verhoosel et al. 2009): while the dissipation
constraint is blind (tangent and secant still alike), a step is taken in displacement control.

The facet state is committed only at converged steps. Step length: x ``grow`` after a step of
at most ``easy_iterations`` iterations (2 x that while the step is shorter than the control's
first step), halved after a failed attempt (at most ``max_cuts`` in a row, never below
``min_step`` x the control's first step), and a step in which more than ``max_new_cracks`` of
the points start to soften is cut too. With explicit softening (``softening``) the step is
solved with the tensile history held (extrapolated from the last step, ``extrapolate``) and
the full law committed after it; the step is halved while the residual that leaves exceeds
``explicit_tolerance`` and halving reduces it. Where the control gives up and
``relaxation_steps`` > 0, the platen is held and the structure relaxes through damped steps
(a reported jump, the damping's work kept as ``viscous``; across a jump of the law, one
linearly implicit step) until it is in equilibrium again. The run stops with a stated reason
and keeps every converged step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..mechanics.facet_law import TensionConstants, tensile_damage
from .controls import CONTROLS, StepFailure, constraint_for, displacement_control
from .energy import Energy, account, stored_energy
from .newton import linearly_implicit_step, newton_step
from .newton_settings import (
    CRACK_CUTS,
    CUT_HELPS,
    DISSIPATION_CAP,
    DISSIPATION_FIRST,
    FALLBACK_ITERATIONS,
    FORCE_FLOOR,
    LOOSE_RUN,
    NO_DISSIPATION,
    RESIDUAL_CUTS,
    SHORT_STEP_EASY,
    VISCOSITY_GROWTH,
    VISCOSITY_MAX,
    VISCOSITY_MIN,
    WRONG_BRANCH_STEPS,
    Settings,
)
from .path import PathResult, PathSettings, Peak, StepRecord, first_event
from .problem import PathProblem
from .static import respond, solve_free
from .stepping import PeakMixin, SchemeStop

NAME = "newton"
# the Newton loop's state between two steps: what a checkpoint keeps, a resumed run restores
NEWTON_LOOP = ("q", "lam", "f_old", "predictor_D", "damage_old", "energy", "records",
               "failures", "tau", "first", "control", "psi", "prev_increment", "track",
               "iterations", "factorizations", "cuts", "accuracy_cuts", "step",
               "tau_accuracy", "last_explicit_error", "max_secant", "loose_steps",
               "unloading_steps", "viscosity", "relaxed_steps", "growth", "loose_run",
               "out_of_balance_step", "gauge", "state", "held", "control_after",
               "peak_control")


@dataclass
class _Accepted:
    """A converged step before it is booked: its result, control, the held history's
    residual, the damage it leaves and whether shorter steps failed to lower that residual."""

    result: object
    ctrl: str
    explicit_error: float
    damage: np.ndarray
    unhelpful: bool


class NewtonScheme(PeakMixin):
    """Newton steps with a path-following control behind the step interface."""

    LOOP = NEWTON_LOOP

    def __init__(self, problem: PathProblem, path: PathSettings,
                 settings: Settings | None = None):
        settings = settings or Settings()
        gauge = problem.gauge
        if path.control not in CONTROLS:
            raise ValueError(f"control = {path.control!r}: must be one of {CONTROLS}")
        if path.control == "indirect" and gauge is None:
            raise ValueError("indirect control needs a gauge")
        system, height, width = problem.system, problem.height, problem.width
        self.system, self.settings, self.path = system, settings, path
        self.iteration = settings.iteration
        self.max_steps = path.max_steps
        model, asm = system.model, system.assembler
        p, f_hat, free = model.params, model.load_direction, asm.free
        self.report = problem.reported
        self.q, self.lam = np.zeros(model.n_dofs), 0.0
        self.f_old, res0 = respond(system, self.q)      # elastic tangent for the predictor
        self.predictor_D = res0.tangent
        self.force_floor = FORCE_FLOOR * p.sigma_t * width
        self.const = TensionConstants(model.const.sigma_t[system.points],
                                      model.const.H_t[system.points])
        self.damage_old = np.zeros(len(system.points))
        self.crack_limit = max(2.0, settings.max_new_cracks * model.kin.n_points)
        self.energy = Energy(len(system.points))
        self.records: list = []
        self.failures: list[tuple[int, str]] = []
        # first event, and each control's first step length from the unit elastic solution
        self.dq_unit = dq_unit = solve_free(system, f_hat[free])
        dq_unit /= float(f_hat[free] @ dq_unit)              # unit platen displacement
        if gauge is not None and float(gauge[free] @ dq_unit) < 0:
            gauge = -gauge      # the gauge is followed in the direction it first grows
        self.gauge = gauge
        self.tau0 = tau0 = path.initial_strain_step * height
        self.first = {"displacement": tau0,
                      "indirect": abs(float(gauge[free] @ dq_unit)) * tau0
                      if gauge is not None else 0.0,
                      "arc_length": float(np.linalg.norm(dq_unit)) * tau0, "dissipation": 0.0,
                      "dissipation_secant": 0.0}
        self.tau = dict(self.first)
        event = first_event(system, dq_unit, free, model.n_dofs)
        self.tau["displacement"] = (min(event, path.max_axial_strain * height)
                                    if np.isfinite(event) else tau0)
        self.control = "displacement"
        self.psi = 0.0
        self.prev_increment = None
        self.track = Peak()
        self.iterations = self.factorizations = 0
        self.cuts = self.accuracy_cuts = self.step = 0
        self.tau_accuracy = self.last_explicit_error = 0.0
        self.max_secant = 0.0
        self.loose_steps = 0
        self.unloading_steps = 0
        self.explicit = settings.softening == "explicit"
        # the dissipation controls prescribe the history's growth themselves: not extrapolated
        self.extrapolate = (settings.extrapolate
                            and not path.control.startswith("dissipation"))
        self.strict = replace(self.iteration, tol_force_loose=self.iteration.tol_force)
        self.fallback = replace(self.iteration, newton="secant",
                                max_iterations=FALLBACK_ITERATIONS * self.iteration.max_iterations)
        self.viscosity, self.relaxed_steps = 0.0, 0     # viscosity > 0: relaxing
        self.growth = None      # the last step's growth of the maxima, its length and control
        self.loose_run = 0      # converged steps in a row accepted on the loose tolerance
        self.out_of_balance_step = False          # relaxing: one step accepted unconverged
        self.control_after = None   # a control taken for one step (zone_growth): the next's
        self.peak_control = None    # ... and the one that comes back once past the peak

    @property
    def held(self):
        return self.system.held

    @held.setter
    def held(self, value) -> None:
        self.system.held = value

    def resumed(self) -> None:
        """After a restore: the matrix the next step starts from."""
        self.system.assembler.tangent(self.predictor_D)

    # ---- predict, solve, and accept or reject
    def attempt(self) -> _Accepted | None:
        system, settings, tau = self.system, self.settings, self.tau
        model, asm = system.model, system.assembler
        f_hat, free, q, lam = model.load_direction, asm.free, self.q, self.lam
        ctrl = self.control
        if self.viscosity > 0:
            ctrl, constraint = "relaxation", displacement_control(f_hat[free], 0.0)
        else:
            try:
                constraint = constraint_for(ctrl, tau[ctrl], f_hat, self.gauge, q, lam,
                                            self.psi, self.prev_increment, free,
                                            settings.blind_ratio, system, self.predictor_D)
            except StepFailure:
                ctrl = "displacement"      # dissipation still blind: a displacement step
                constraint = constraint_for(ctrl, tau[ctrl], f_hat, self.gauge, q, lam,
                                            self.psi, self.prev_increment, free,
                                            settings.blind_ratio, system)
        crossing, self.out_of_balance_step = self.out_of_balance_step, False
        if self.explicit:
            growth = self.growth
            ratio = (tau[ctrl] / growth[2] if self.extrapolate and growth is not None
                     and ctrl == growth[3] and self.viscosity == 0 else 0.0)
            system.held = _held_history(system.state, growth, ratio)
        scale = max(self.force_floor, self.peak)
        if crossing:
            result = linearly_implicit_step(system, q, lam, f_hat, constraint, self.explicit,
                                            self.viscosity)
        else:
            result = newton_step(system, q, lam, f_hat, constraint,
                                 self.strict if self.viscosity > 0 else self.iteration,
                                 scale, self.viscosity)
        if (not result.converged and settings.method == "full" and settings.fallback
                and self.viscosity == 0):
            # the same step again with secant iterations: slower, but they do not cycle
            self.iterations += result.iterations
            self.factorizations += result.iterations       # the failed ones factored too
            asm.tangent(self.predictor_D)
            result = newton_step(system, q, lam, f_hat, constraint, self.fallback,
                                 force_scale=scale)
        self.iterations += result.iterations
        self.factorizations += 0 if settings.method == "modified" else result.iterations
        explicit_error = 0.0
        if result.converged and (self.explicit or self.viscosity > 0):
            # the step was solved with the tensile history held (or with damping): commit
            # the full law at the converged displacements (held: its stresses are at most
            # the held ones)
            f_full, full = respond(system, result.q, "none")
            explicit_error = float(np.max(np.abs(f_full - result.f_int)[free])) / scale
            result.state, result.f_int = full.state, f_full
        damage = (tensile_damage(model.params, self.const, result.state) if result.converged
                  else None)
        new_cracks = (asm.sum_over_ranks(np.sum((damage > 0) & (self.damage_old == 0)))
                      if result.converged else 0.0)
        # accuracy cuts: for the new cracks at most 3; for the residual the held history
        # leaves, while halving the step reduces it (by 20 % at least), at most 8
        relaxing = self.viscosity > 0
        too_many = (new_cracks > self.crack_limit and self.accuracy_cuts < CRACK_CUTS
                    and not relaxing)
        helps = self.accuracy_cuts == 0 or explicit_error < CUT_HELPS * self.last_explicit_error
        too_coarse = (explicit_error > settings.explicit_tolerance and helps
                      and self.accuracy_cuts < RESIDUAL_CUTS and not relaxing)
        unhelpful = explicit_error > settings.explicit_tolerance and not too_coarse
        self.last_explicit_error = explicit_error
        # past the peak, a stalled dissipation step whose best iterate unloads (load and platen
        # displacement both fall): the start of a wrong branch, not a step; a shorter one is
        # tried (before the peak such a step may be the snap-back itself)
        drifts = (result.converged and result.loose and ctrl.startswith("dissipation")
                  and self.track.passed_before and result.lam < self.lam
                  and float(f_hat @ result.q) < float(f_hat @ self.q))
        if result.converged and not too_many and not too_coarse and not drifts:
            return _Accepted(result, ctrl, explicit_error, damage, unhelpful)
        reason = result.reason if not result.converged else (
            f"{new_cracks:.0f} points started to soften in one step" if too_many else
            "stalled on elastic unloading" if drifts else
            f"softening within the step left a residual of {explicit_error:.1%}")
        self.failures.append((self.step + 1,
                              f"{ctrl}: {reason} (step {tau.get(ctrl, 0.0):.3g})"))
        self.cuts += 1
        if result.converged:
            self.tau_accuracy = tau[ctrl] if self.accuracy_cuts == 0 else self.tau_accuracy
            self.accuracy_cuts += 1
        asm.tangent(self.predictor_D)          # the same predictor for the retry
        if relaxing:          # a relaxation step failed: more damping, then a step across
            if self.viscosity < VISCOSITY_MAX * settings.relaxation_viscosity:
                self.viscosity *= VISCOSITY_GROWTH
            elif not crossing:
                self.failures.append((self.step + 1, "relaxation: one linearly implicit "
                                                     "step accepted out of balance"))
                self.out_of_balance_step = True
            else:
                raise SchemeStop(f"step {self.step + 1}: relaxation failed (last: {reason})")
            return None
        tau[ctrl] *= 0.5
        if self.cuts > settings.max_cuts or tau[ctrl] < settings.min_step * self.first[ctrl]:
            if settings.relaxation_steps > 0 and self.step > 0:
                # let the structure jump: relax at a fixed platen displacement
                self.failures.append((self.step + 1, f"{ctrl}: gave up; relaxing at a fixed "
                                                     "platen displacement (a jump)"))
                self.viscosity, self.relaxed_steps = settings.relaxation_viscosity, 0
                tau[ctrl] *= 2.0 ** self.cuts
                self.cuts = self.accuracy_cuts = 0
                return None
            if ctrl == "dissipation" and self.track.passed_before:
                # the exact dissipation stalls where the secant form (its own linearised
                # rate) still steps: it takes over, from its first step length
                self.failures.append((self.step + 1, "dissipation: gave up; "
                                                     "dissipation_secant from here"))
                self.control = "dissipation_secant"
                self.first["dissipation_secant"] = tau["dissipation_secant"] = (
                    DISSIPATION_FIRST * self.max_secant)
                self.cuts = self.accuracy_cuts = 0
                return None
            raise SchemeStop(f"step {self.step + 1}: {ctrl} failed {self.cuts} times in a "
                             f"row, step {tau[ctrl]:.3g} (last: {reason})")
        return None

    # ---- book a converged step
    def commit(self, acc: _Accepted) -> StepRecord:
        system, settings, tau = self.system, self.settings, self.tau
        model, asm = system.model, system.assembler
        f_hat, free = model.load_direction, asm.free
        result, ctrl = acc.result, acc.ctrl
        self.step += 1
        if acc.unhelpful and self.accuracy_cuts:   # shorter steps did not help: not kept
            tau[ctrl] = self.tau_accuracy
        self.cuts = self.accuracy_cuts = 0
        self.loose_steps += int(result.loose)
        self.loose_run = self.loose_run + 1 if result.loose and self.viscosity == 0 else 0
        self.dq = result.q - self.q
        account(self.energy, system, result, self.q, self.lam, self.f_old, f_hat,
                self.viscosity)
        lam, peak = self.lam, self.peak
        jump = self.viscosity > 0 or (peak > 0 and lam - result.lam
                                      > settings.jump_fraction * peak)
        if jump and self.viscosity == 0:
            self.failures.append((self.step, f"{ctrl}: the load dropped by "
                                             f"{(lam - result.lam) / peak:.0%} of the peak "
                                             "in one step"))
        self.q, self.lam, self.f_old = result.q, result.lam, result.f_int
        self.growth = (result.state.eps_N_max - system.state.eps_N_max,
                       result.state.eps_T_max - system.state.eps_T_max, tau.get(ctrl, 0.0),
                       ctrl)
        system.state, self.damage_old = result.state, acc.damage
        if self.explicit:        # the next step's predictor: the held law at the new history
            system.held = _held_history(system.state, self.growth, float(self.extrapolate))
            self.predictor_D = respond(system, self.q, "consistent", True)[1].tangent
        elif result.tangent is not None:      # the matrix holds this tangent now
            self.predictor_D = result.tangent
        q, energy, report = self.q, self.energy, self.report
        # the full law's out-of-balance at the accepted state (damping forces excluded:
        # relaxation steps are marked as jumps)
        out_of_balance = float(np.max(np.abs(result.f_int[free] - self.lam * f_hat[free]))
                               ) / max(self.force_floor, peak, self.lam)
        rec = StepRecord(
            step=self.step, force=self.lam, displacement=float(f_hat @ q),
            gauge=float(report @ q) if report is not None else 0.0,
            external_work=energy.external, internal_work=energy.internal,
            elastic_energy=stored_energy(system, q),
            dissipated_tension=asm.sum_over_ranks(energy.tension.sum()),
            dissipated_compression=asm.sum_over_ranks(energy.compression.sum()),
            iterations=result.iterations, control=ctrl, step_length=tau.get(ctrl, 0.0),
            jump=jump, viscous=energy.viscous, out_of_balance=out_of_balance)
        self._accepted = acc
        return rec

    # ---- the wrong branch, the relaxation's end, the next step's control and length
    def next_length(self, rec) -> str | None:
        settings, tau, first = self.settings, self.tau, self.first
        acc = self._accepted
        result, ctrl = acc.result, acc.ctrl
        free = self.system.assembler.free
        f_hat = self.system.model.load_direction
        lam = self.lam
        # wrong branch: the path turned back along elastic unloading (load and displacement
        # fall, nothing dissipates) instead of following the softening branch
        prev_rec = self.records[-2] if len(self.records) > 1 else None
        unloading = (prev_rec is not None and self.track.passed_before
                     and rec.displacement < prev_rec.displacement
                     and rec.force < prev_rec.force
                     and rec.dissipated - prev_rec.dissipated
                     <= NO_DISSIPATION * abs(rec.external_work))
        self.unloading_steps = self.unloading_steps + 1 if unloading else 0
        if self.unloading_steps >= WRONG_BRANCH_STEPS:
            self.failures.append((self.step, f"{ctrl}: wrong branch (elastic unloading)"))
            return f"step {self.step}: {ctrl} turned back onto elastic unloading (wrong branch)"
        if self.viscosity > 0:
            self.relaxed_steps += 1
            out_of_balance = np.max(np.abs(result.f_int[free] - lam * f_hat[free]))
            if out_of_balance <= settings.tol_force_loose * max(self.force_floor,
                                                                       self.peak):
                self.viscosity = 0.0          # in equilibrium again: the control resumes
            elif self.relaxed_steps >= settings.relaxation_steps:
                return (f"step {self.step}: the relaxation did not settle in "
                        f"{self.relaxed_steps} steps")
            else:    # a step that converged: less damping, faster (a slow creep towards a
                # distant equilibrium would otherwise take thousands of steps)
                self.viscosity = max(VISCOSITY_MIN * settings.relaxation_viscosity,
                                     self.viscosity / 2)
        elif self.loose_run >= LOOSE_RUN and settings.relaxation_steps > 0:
            # steps that only reach the loose tolerance, one after another: the control
            # creeps (measured: 1870 steps at 0.56 x peak, ending at 3e-7 mm, on a paper
            # specimen); let it jump instead
            self.failures.append((self.step, f"{ctrl}: {self.loose_run} steps in a row only "
                                             "reached the loose tolerance; relaxing at a "
                                             "fixed platen displacement"))
            self.viscosity, self.relaxed_steps = settings.relaxation_viscosity, 0
            self.loose_run = 0
            # loose steps do not grow the step: resume no shorter than the first step
            tau[ctrl] = max(tau[ctrl], first[ctrl])
        if self.control_after is not None and ctrl != "relaxation":
            self.control, self.control_after = self.control_after, None
        if self.peak_control is not None and self.track.passed and self.control_after is None:
            self.control, self.peak_control = self.peak_control, None
        if ctrl == "relaxation":
            pass
        elif self.step == 1:
            tau["displacement"] = self.tau0
            if self.path.control != "displacement":
                self.control = self.path.control
            if self.path.control == "arc_length" and settings.arc_length == "spherical":
                self.psi = float(np.linalg.norm(self.dq_unit)) / max(
                    abs(lam) / max(rec.displacement, 1e-300), 1e-300)
        elif (result.iterations <= settings.easy_iterations * (
                SHORT_STEP_EASY if tau.get(ctrl, 0.0) < first[ctrl] else 1)
              and acc.explicit_error <= settings.explicit_tolerance):
            # (a step whose explicit residual is over the tolerance, unhelped by halving,
            # does not grow: a tighter tolerance must not give longer steps). Below the
            # first step the iterations are set by the law's switches, not by the step
            # (9 a step at 1/36 of it, for 2700 steps, on a paper specimen's softening
            # plateau): a step cut there must be able to grow back
            cap = (DISSIPATION_CAP * self.max_secant if ctrl.startswith("dissipation")
                   else settings.max_growth * first[ctrl])
            tau[ctrl] = min(tau[ctrl] * settings.grow, cap)
        self.max_secant = max(self.max_secant, 0.5 * lam * rec.displacement)
        if self.control.startswith("dissipation") and first[self.control] == 0.0:
            first[self.control] = tau[self.control] = DISSIPATION_FIRST * self.max_secant
        self.prev_increment = self.dq[free]
        return None

    def result(self, stop: str, complete: bool, wall: float) -> PathResult:
        return PathResult(self.records, stop, self.failures, self.iterations,
                          self.factorizations, wall, self.q, self.loose_steps, complete)


def _held_history(state, growth, ratio: float):
    """The history an explicit step holds: the committed maxima of eq (28), extrapolated by
    ``ratio`` (this step's length / the last one's) times their growth in the last step, as
    IMPL-EX does (Oliver, Huespe & Cante 2008): held constant, a softening point lags its
    boundary by a whole step and the path overshoots by the first-order error."""
    if growth is None or ratio <= 0.0:
        return state
    return replace(state, eps_N_max=state.eps_N_max + ratio * growth[0],
                   eps_T_max=state.eps_T_max + ratio * growth[1])


Scheme = NewtonScheme
