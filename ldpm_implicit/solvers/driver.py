"""The quasi-static step driver: load steps, adaptive step length, control switching, energy.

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
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np

from ..mechanics.facet_law import (
    TensionConstants,
    facet_response,
    sigma_0,
    tensile_damage,
)
from .controls import (
    ArcLength,
    ExactDissipation,
    StepFailure,
    displacement_control,
    dissipation_control,
    indirect_control,
)
from .energy import Energy, account, elastic_energy
from .explicit_dynamics import DynamicsSettings
from .implex import ImplexSettings
from .newton import NewtonSettings, linearly_implicit_step, newton_step
from .static import System, respond, solve_free

CONTROLS = ("displacement", "arc_length", "indirect", "dissipation", "dissipation_secant")
# the Newton loop's state between two steps: what a checkpoint keeps, a resumed run restores
NEWTON_LOOP = ("q", "lam", "f_old", "predictor_D", "damage_old", "energy", "records",
               "failures", "tau", "first", "control", "psi", "prev_increment", "peak",
               "passed_peak", "iterations", "factorizations", "cuts", "accuracy_cuts", "step",
               "tau_accuracy", "last_explicit_error", "max_secant", "loose_steps",
               "unloading_steps", "viscosity", "relaxed_steps", "growth", "loose_run",
               "out_of_balance_step", "gauge", "state", "held")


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
    if settings.control not in CONTROLS:
        raise ValueError(f"control = {settings.control!r}: must be one of {CONTROLS}")
    if settings.control == "indirect" and gauge is None:
        raise ValueError("indirect control needs a gauge")
    t_start = time.perf_counter()
    model, asm = system.model, system.assembler
    p, f_hat, free = model.params, model.load_direction, asm.free
    report = lateral if lateral is not None else gauge
    q, lam = np.zeros(model.n_dofs), 0.0
    f_old, res0 = respond(system, q)          # elastic tangent for the first predictor
    predictor_D = res0.tangent
    force_floor = 1e-3 * p.sigma_t * width
    const = TensionConstants(model.const.sigma_t[system.points], model.const.H_t[system.points])
    damage_old = np.zeros(len(system.points))
    crack_limit = max(2.0, settings.max_new_cracks * model.kin.n_points)
    energy = Energy(len(system.points))
    records: list[StepRecord] = []
    failures: list[tuple[int, str]] = []

    # first event, and each control's first step length from the unit elastic solution
    dq_unit = solve_free(system, f_hat[free])
    dq_unit /= float(f_hat[free] @ dq_unit)              # unit platen displacement
    if gauge is not None and float(gauge[free] @ dq_unit) < 0:
        gauge = -gauge          # the gauge is followed in the direction it first grows
    tau0 = settings.initial_strain_step * height
    first = {"displacement": tau0, "indirect": abs(float(gauge[free] @ dq_unit)) * tau0
             if gauge is not None else 0.0,
             "arc_length": float(np.linalg.norm(dq_unit)) * tau0, "dissipation": 0.0,
             "dissipation_secant": 0.0}
    tau = dict(first)
    event = _first_event(system, dq_unit, free, model.n_dofs)
    tau["displacement"] = min(event, settings.max_axial_strain * height) \
        if np.isfinite(event) else tau0
    control = "displacement"
    psi = 0.0
    prev_increment = None
    peak, passed_peak = 0.0, False
    iterations = factorizations = 0
    cuts = accuracy_cuts = step = 0
    tau_accuracy = last_explicit_error = 0.0
    max_secant = 0.0
    loose_steps = 0
    unloading_steps = 0
    explicit = settings.newton.softening == "explicit"
    # the dissipation controls prescribe the history's growth themselves: not extrapolated
    extrapolate = settings.extrapolate and not settings.control.startswith("dissipation")
    strict = replace(settings.newton, tol_force_loose=settings.newton.tol_force)
    fallback = replace(settings.newton, newton="secant",
                       max_iterations=4 * settings.newton.max_iterations)
    stop = f"maximum number of steps ({settings.max_steps}) reached"
    viscosity, relaxed_steps = 0.0, 0         # viscosity > 0: relaxing
    growth = None             # the last step's growth of the maxima, its length and control
    loose_run = 0             # converged steps in a row accepted on the loose tolerance
    out_of_balance_step = False               # relaxing: one step accepted unconverged
    complete = True
    if resume is not None:
        (q, lam, f_old, predictor_D, damage_old, energy, records, failures, tau, first,
         control, psi, prev_increment, peak, passed_peak, iterations, factorizations, cuts,
         accuracy_cuts, step, tau_accuracy, last_explicit_error, max_secant, loose_steps,
         unloading_steps, viscosity, relaxed_steps, growth, loose_run, out_of_balance_step,
         gauge, system.state, system.held) = (resume[k] for k in NEWTON_LOOP)
        asm.tangent(predictor_D)          # the matrix the next step starts from
    while step < settings.max_steps:
        # checked before every attempt, failed ones too (a run of cuts and damped retries
        # took 45 s past a 150 s cap)
        if why := out_of_time(settings, t_start):
            stop, complete = why, False
            break
        ctrl = control
        if viscosity > 0:
            ctrl, constraint = "relaxation", displacement_control(f_hat[free], 0.0)
        else:
            try:
                constraint = _constraint(ctrl, tau[ctrl], f_hat, gauge, q, lam, psi,
                                         prev_increment, free, settings.blind_ratio, system,
                                         predictor_D)
            except StepFailure:
                ctrl = "displacement"      # dissipation still blind: a displacement step
                constraint = _constraint(ctrl, tau[ctrl], f_hat, gauge, q, lam, psi,
                                         prev_increment, free, settings.blind_ratio, system)
        crossing, out_of_balance_step = out_of_balance_step, False
        if explicit:
            ratio = (tau[ctrl] / growth[2] if extrapolate and growth is not None
                     and ctrl == growth[3] and viscosity == 0 else 0.0)
            system.held = _held_history(system.state, growth, ratio)
        if crossing:
            result = linearly_implicit_step(system, q, lam, f_hat, constraint, explicit,
                                            viscosity)
        else:
            result = newton_step(system, q, lam, f_hat, constraint,
                                 strict if viscosity > 0 else settings.newton,
                                 max(force_floor, peak), viscosity)
        if (not result.converged and settings.newton.newton == "full" and settings.fallback
                and viscosity == 0):
            # the same step again with secant iterations: slower, but they do not cycle
            iterations += result.iterations
            asm.tangent(predictor_D)
            result = newton_step(system, q, lam, f_hat, constraint, fallback, force_scale=max(
                force_floor, peak))
        iterations += result.iterations
        factorizations += 0 if settings.newton.newton == "modified" else result.iterations
        explicit_error = 0.0
        if result.converged and (explicit or viscosity > 0):
            # the step was solved with the tensile history held (or with damping): commit
            # the full law at the converged displacements (held: its stresses are at most
            # the held ones)
            f_full, full = respond(system, result.q, "none")
            explicit_error = float(np.max(np.abs(f_full - result.f_int)[free])) / max(
                force_floor, peak)
            result.state, result.f_int = full.state, f_full
        damage = tensile_damage(p, const, result.state) if result.converged else None
        new_cracks = (asm.sum_over_ranks(np.sum((damage > 0) & (damage_old == 0)))
                      if result.converged else 0.0)
        # accuracy cuts: for the new cracks at most 3; for the residual the held history
        # leaves, while halving the step reduces it (by 20 % at least), at most 8
        too_many = new_cracks > crack_limit and accuracy_cuts < 3 and viscosity == 0
        helps = accuracy_cuts == 0 or explicit_error < 0.8 * last_explicit_error
        too_coarse = (explicit_error > settings.explicit_tolerance and helps
                      and accuracy_cuts < 8 and viscosity == 0)
        unhelpful = explicit_error > settings.explicit_tolerance and not too_coarse
        last_explicit_error = explicit_error
        if not result.converged or too_many or too_coarse:
            reason = result.reason if not result.converged else (
                f"{new_cracks:.0f} points started to soften in one step" if too_many else
                f"softening within the step left a residual of {explicit_error:.1%}")
            failures.append((step + 1, f"{ctrl}: {reason} (step {tau.get(ctrl, 0.0):.3g})"))
            cuts += 1
            if result.converged:
                tau_accuracy = tau[ctrl] if accuracy_cuts == 0 else tau_accuracy
                accuracy_cuts += 1
            asm.tangent(predictor_D)          # the same predictor for the retry
            if viscosity > 0:        # a relaxation step failed: more damping, then a
                if viscosity < 64.0 * settings.relaxation_viscosity:   # step across
                    viscosity *= 4.0
                elif not crossing:
                    failures.append((step + 1, "relaxation: one linearly implicit step "
                                               "accepted out of balance"))
                    out_of_balance_step = True
                else:
                    stop = f"step {step + 1}: relaxation failed (last: {reason})"
                    complete = False
                    break
                continue
            tau[ctrl] *= 0.5
            if cuts > settings.max_cuts or tau[ctrl] < settings.min_step * first[ctrl]:
                if settings.relaxation_steps > 0 and step > 0:
                    # let the structure jump: relax at a fixed platen displacement
                    failures.append((step + 1, f"{ctrl}: gave up; relaxing at a fixed "
                                               "platen displacement (a jump)"))
                    viscosity, relaxed_steps = settings.relaxation_viscosity, 0
                    tau[ctrl] *= 2.0 ** cuts
                    cuts = accuracy_cuts = 0
                    continue
                stop = (f"step {step + 1}: {ctrl} failed {cuts} times in a row, step "
                        f"{tau[ctrl]:.3g} (last: {reason})")
                complete = False
                break
            continue
        step += 1
        if unhelpful and accuracy_cuts:   # shorter steps did not help: do not keep them
            tau[ctrl] = tau_accuracy
        cuts = accuracy_cuts = 0
        loose_steps += int(result.loose)
        loose_run = loose_run + 1 if result.loose and viscosity == 0 else 0
        dq = result.q - q
        account(energy, system, result, q, lam, f_old, f_hat, viscosity)
        jump = viscosity > 0 or (peak > 0 and lam - result.lam > settings.jump_fraction * peak)
        if jump and viscosity == 0:
            failures.append((step, f"{ctrl}: the load dropped by "
                                   f"{(lam - result.lam) / peak:.0%} of the peak in one step"))
        q, lam, f_old = result.q, result.lam, result.f_int
        growth = (result.state.eps_N_max - system.state.eps_N_max,
                  result.state.eps_T_max - system.state.eps_T_max, tau.get(ctrl, 0.0), ctrl)
        system.state, damage_old = result.state, damage
        if explicit:        # the next step's predictor: the held law at the new history
            system.held = _held_history(system.state, growth, float(extrapolate))
            predictor_D = respond(system, q, "consistent", True)[1].tangent
        elif result.tangent is not None:      # the matrix holds this tangent now
            predictor_D = result.tangent
        rec = StepRecord(step, lam, float(f_hat @ q),
                         float(report @ q) if report is not None else 0.0,
                         energy.external, energy.internal,
                         asm.sum_over_ranks(elastic_energy(system, system.state).sum()),
                         asm.sum_over_ranks(energy.tension.sum()),
                         asm.sum_over_ranks(energy.compression.sum()),
                         result.iterations, ctrl, tau.get(ctrl, 0.0), jump,
                         energy.viscous)
        # the full law's out-of-balance at the accepted state (damping forces excluded:
        # relaxation steps are marked as jumps)
        rec.out_of_balance = float(np.max(np.abs(result.f_int[free] - lam * f_hat[free]))) / max(
            force_floor, peak, lam)
        records.append(rec)
        if on_step is not None:
            on_step(rec, q, system.state)
        # wrong branch: the path turned back along elastic unloading (load and displacement
        # fall, nothing dissipates) instead of following the softening branch
        prev_rec = records[-2] if len(records) > 1 else None
        unloading = (prev_rec is not None and passed_peak
                     and rec.displacement < prev_rec.displacement
                     and rec.force < prev_rec.force
                     and rec.dissipated - prev_rec.dissipated
                     <= 1e-7 * abs(rec.external_work))
        unloading_steps = unloading_steps + 1 if unloading else 0
        if unloading_steps >= 3:
            failures.append((step, f"{ctrl}: wrong branch (elastic unloading)"))
            stop = f"step {step}: {ctrl} turned back onto elastic unloading (wrong branch)"
            complete = False
            break
        peak = max(peak, lam)
        passed_peak = passed_peak or lam < 0.98 * peak
        if viscosity > 0:
            relaxed_steps += 1
            out_of_balance = np.max(np.abs(result.f_int[free] - lam * f_hat[free]))
            if out_of_balance <= settings.newton.tol_force_loose * max(force_floor, peak):
                viscosity = 0.0          # in equilibrium again: the control resumes
            elif relaxed_steps >= settings.relaxation_steps:
                stop = f"step {step}: the relaxation did not settle in {relaxed_steps} steps"
                complete = False
                break
            else:    # a step that converged: less damping, faster (a slow creep towards a
                # distant equilibrium would otherwise take thousands of steps)
                viscosity = max(1e-3 * settings.relaxation_viscosity, viscosity / 2.0)
        elif loose_run >= 5 and settings.relaxation_steps > 0:
            # steps that only reach the loose tolerance, one after another: the control
            # creeps (measured: 1870 steps at 0.56 x peak, ending at 3e-7 mm, on a paper
            # specimen); let it jump instead
            failures.append((step, f"{ctrl}: {loose_run} steps in a row only reached the "
                                   "loose tolerance; relaxing at a fixed platen displacement"))
            viscosity, relaxed_steps, loose_run = settings.relaxation_viscosity, 0, 0
            # loose steps do not grow the step: resume no shorter than the first step
            tau[ctrl] = max(tau[ctrl], first[ctrl])
        # ---- the next step's control and length
        if ctrl == "relaxation":
            pass
        elif step == 1:
            tau["displacement"] = tau0
            if settings.control != "displacement":
                control = settings.control
            if settings.control == "arc_length" and settings.arc_length == "spherical":
                psi = float(np.linalg.norm(dq_unit)) / max(abs(lam) / max(rec.displacement,
                                                                          1e-300), 1e-300)
        elif (result.iterations <= settings.easy_iterations * (
                2 if tau.get(ctrl, 0.0) < first[ctrl] else 1)
              and explicit_error <= settings.explicit_tolerance):
            # (a step whose explicit residual is over the tolerance, unhelped by halving,
            # does not grow: a tighter tolerance must not give longer steps). Below the
            # first step the iterations are set by the law's switches, not by the step
            # (9 a step at 1/36 of it, for 2700 steps, on a paper specimen's softening
            # plateau): a step cut there must be able to grow back
            cap = (0.05 * max_secant if ctrl.startswith("dissipation")
                   else settings.max_growth * first[ctrl])
            tau[ctrl] = min(tau[ctrl] * settings.grow, cap)
        max_secant = max(max_secant, 0.5 * lam * rec.displacement)
        if control.startswith("dissipation") and first[control] == 0.0:
            # 1/1000 of the secant energy at the first event; later capped at 5 % of the
            # largest secant energy so far
            first[control] = tau[control] = 1e-3 * max_secant
        prev_increment = dq[free]
        reached = target_reached(settings, lam, peak, passed_peak, rec.displacement, height,
                                 rec.gauge / width)
        if reached:
            stop = reached
            break
        if on_checkpoint is not None:
            scope = {**locals(), "state": system.state, "held": system.held}
            on_checkpoint({k: scope[k] for k in NEWTON_LOOP})
    # the step cap is a safety stop, not a target: a run that hit it is incomplete
    return PathResult(records, stop, failures, iterations, factorizations,
                      time.perf_counter() - t_start, q, loose_steps,
                      complete and not stop.startswith("maximum number of steps"))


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


def _constraint(control, tau, f_hat, gauge, q, lam, psi, prev, free, blind_ratio, system,
                predictor_D=None):
    fh = f_hat[free]
    if control == "displacement":
        return displacement_control(fh, tau)
    if control == "indirect":
        return indirect_control(gauge[free], tau)
    if control in ("dissipation", "dissipation_secant"):
        # blind while (almost) nothing dissipates: the dissipation rate per unit load
        # against the work rate (or, secant form: tangent and secant compliance alike)
        dq_f = solve_free(system, fh)
        work_rate = abs(lam * float(fh @ dq_f))
        if control == "dissipation":
            c = ExactDissipation(system, tau, SimpleNamespace(tangent=predictor_D))
            rate = abs(float(c.h_q @ dq_f))
        else:
            c = dissipation_control(fh, q[free], lam, tau)
            rate = abs(float(c.h_q @ dq_f) + c.h_l)
            work_rate = 0.5 * (work_rate + abs(float(fh @ q[free])))
        if rate <= blind_ratio * work_rate:
            raise StepFailure("dissipation: blind (no dissipation yet)")
        return c
    return ArcLength(tau, psi, float(fh @ fh), prev)


def _held_history(state, growth, ratio: float):
    """The history an explicit step holds: the committed maxima of eq (28), extrapolated by
    ``ratio`` (this step's length / the last one's) times their growth in the last step, as
    IMPL-EX does (Oliver, Huespe & Cante 2008): held constant, a softening point lags its
    boundary by a whole step and the path overshoots by the first-order error."""
    if growth is None or ratio <= 0.0:
        return state
    return replace(state, eps_N_max=state.eps_N_max + ratio * growth[0],
                   eps_T_max=state.eps_T_max + ratio * growth[1])


def _first_event(system: System, dq_unit, free, n_dofs) -> float:
    """Platen displacement (mm) at which the first facet reaches its strength, elastically:
    tension sigma / sigma_0(omega), compression |sigma_N| / sigma_c0, shear |sigma_T| / sigma_s.
    """
    model = system.model
    q = np.zeros(n_dofs)
    q[free] = dq_unit
    eN, eT, eV = model.kin.strains(q, system.points)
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
