"""IMPL-EX steps: about one factorization and one linear solve per load step (Oliver, Huespe
& Cante 2008), every step checked against the full law (docs/solvers.md, "Step schemes").

Within a step each computational point answers with a stress linear in its strains,
s~(e) = s0 + S (e - e_n) (``linear_law``): its branch and slope taken at the extrapolated
strains e* = e_n + r De_n (r = this step / the last; e_n where the point's last two
increments alternate; plus the growth of a growing increment, ``extrapolate_growth``): the
secant of the extrapolated damage on the tensile boundary, the elastic stiffness inside it,
the secant to the boundary at an open gap, the law's consistent
tangent in compression and friction. The step's problem K(S) Dq = (lambda + Dl) f_hat -
f~(q_n) + (1 - feedback) R_n, c . Dq = tau, is one factorization and two solves, the
constraint met exactly (R_n: the last step's out-of-balance of the full law).

After the solve the full law is evaluated from the committed state and committed. Its
out-of-balance ||f_int - lambda f_hat||_inf over the free DOFs, relative to the largest load
so far, is the step's error; the step length aims at ``target`` (``softening_target`` past
the peak and below ``softening_below`` x it). There a step over ``tolerance`` first takes a
few secant iterations on the full law at its full length and is kept if they bring it within
(``corrections_first``; the next step then grows by ``grow_corrected``). Otherwise the step
is shortened while that helps (to ``min_step`` x the control's first step) and tried once
without extrapolation; over ``correct_above`` the secant iterations follow; a step still
over the tolerance, or whose out-of-balance did more than ``energy_tolerance`` of the
external work, is accepted *marked* (``jump``) with its work booked as ``jump_work``, never
silently; so is a step in which a cracked facet opens from compression and loses its shear
(``mark_openings``: the law's jump), which keeps its extrapolation. The norm weighs each DOF's
residual as it is (``balance`` = "dofs", up to the softening branch by default) or the cells'
moments over their radii of gyration (``softening_balance`` = "forces", on it). From the
``chord_after``-th marked step in a row (past the peak, below ``softening_below`` x it), the
points whose last two increments alternate answer with the chord of their last increment.

Controls: the first step in displacement control to the first facet's strength, then
``displacement`` or ``indirect`` (a gauge, e.g. the lateral expansion of a compressed
specimen, which grows monotonically through snap-backs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controls import LINEAR_CONTROLS
from .energy import (
    Committed,
    Energy,
    account,
    account_path,
    snapshot_energy,
    stored_energy,
)
from .implex_law import (
    Trial,
    balance_weights,
    chords,
    correct,
    extrapolated,
    linear_step,
    opened_losing_shear,
    own_error,
)
from .implex_passage import dynamic_passage
from .implex_settings import Settings
from .path import PathResult, PathSettings, Peak, StepRecord, first_event
from .problem import PathProblem
from .static import respond, solve_free
from .stepping import PeakMixin, SchemeStop

NAME = "implex"
CONTROLS = LINEAR_CONTROLS
# the loop's state between two steps: what a checkpoint keeps, a resumed run restores
IMPLEX_LOOP = ("q", "lam", "f_n", "energy", "records", "failures", "eps_n", "de_last",
               "de_prev", "ds_last", "tau_last", "tau", "c", "track", "factorizations",
               "corrections", "trusted", "jump_work", "step", "gauge", "damping_work",
               "evaluations", "over_run", "corrected", "state")
# the step-length rules' numbers (docs/solvers.md, "IMPL-EX's step length")
FORCE_FLOOR = 1e-3       # x sigma_t x width: the least force a step's error is judged by
SAFETY = 0.9             # a step aims at 0.9 x the length its error suggests
MOST_CUT = 0.2           # a retried step at least 0.2 x the one it retries
HELPS = 0.8              # a shorter retry must cut the error to below 0.8 x the last
NEAR_SHORTEST = 4.0      # a step under 4 x the shortest is "near the shortest" ...
OUT_OF_SHORTEST = 1.5    # ... and grows by 1.5 x, whatever its error
HALVE = 0.5              # a marked step before the peak halves the next
OVER_RUN_CORRECTED = 2   # from the 2nd marked step in a row, corrections are taken again


def step_factor(ix: Settings, err: float, tau: float, min_tau: float, passed_peak: bool,
                softening: bool, corrected: bool) -> float:
    """The next step's length over this one's (its rule: docs/solvers.md, "IMPL-EX's step
    length"): grow below the target (``softening_target`` on the softening branch), hold
    between it and the tolerance, halve over it before the peak; near the shortest step
    grow out of it; past the peak an error within the target never shortens the step, and
    a step kept by its corrections grows by at least ``grow_corrected``. ``err``: the step's
    error (past the peak its own error)."""
    target = ix.softening_target if softening else ix.target
    near_shortest = tau < NEAR_SHORTEST * min_tau
    if err <= target:
        factor = ix.grow if err <= 0 else min(ix.grow, SAFETY * np.sqrt(target / err))
        if passed_peak:
            factor = max(factor, OUT_OF_SHORTEST if near_shortest else 1.0)
    elif near_shortest:
        factor = OUT_OF_SHORTEST
    else:
        factor = 1.0 if err <= ix.tolerance or passed_peak else HALVE
    if corrected and err <= ix.tolerance:
        factor = max(factor, ix.grow_corrected)
    return factor


@dataclass
class _Step:
    """An accepted IMPL-EX step before it is booked: its solved trial (q, lam, f_int, the
    full law's response, error, the increment of the free DOFs, the dynamic passage it
    took) and its own error (what its length is judged by past the peak)."""

    trial: Trial
    own: float = float("nan")


class ImplexScheme(PeakMixin):
    """IMPL-EX steps behind the step interface of stepping.py."""

    LOOP = IMPLEX_LOOP

    def __init__(self, problem: PathProblem, path: PathSettings,
                 settings: Settings | None = None):
        system, height, width = problem.system, problem.height, problem.width
        self.system, self.path, self.height = system, path, height
        self.masses, self.density = problem.masses, problem.density
        self.ix = ix = settings or Settings()
        model, asm = system.model, system.assembler
        self.fh = fh = model.load_direction[asm.free]
        self.report = problem.reported
        self.max_steps = path.max_steps
        npts = len(system.points)
        self.q, self.lam = np.zeros(model.n_dofs), 0.0
        self.f_n = np.zeros(model.n_dofs)
        respond(system, self.q)
        dq_unit = solve_free(system, fh)
        dq_unit /= float(fh @ dq_unit)
        self.control = control = path.control
        if control not in CONTROLS:
            raise ValueError(f"scheme = 'implex' needs control = 'displacement' or "
                             f"'indirect', not {control!r}")
        gauge = problem.gauge
        if control == "indirect":
            if gauge is None:
                raise ValueError("indirect control needs a gauge")
            if float(gauge[asm.free] @ dq_unit) < 0:
                gauge = -gauge
        self.gauge = gauge
        self.c_ctrl = fh if control == "displacement" else gauge[asm.free]
        tau0 = path.initial_strain_step * height
        # the control's first step (its unit)
        self.first = tau0 * abs(float(self.c_ctrl @ dq_unit))
        event = first_event(system, dq_unit, asm.free, model.n_dofs)
        self.tau = (min(event, path.max_axial_strain * height) if np.isfinite(event)
                    else tau0)
        self.c = fh
        self.floor = FORCE_FLOOR * model.params.sigma_t * width
        # the out-of-balance measures' factors, all DOFs and the free ones (None: as they
        # are), before the softening branch and on it
        self.weights = {}
        for softening, measure in ((False, ix.balance), (True, ix.softening_balance)):
            w = balance_weights(system, measure)
            self.weights[softening] = (w, None if w is None else w[asm.free])
        self.energy = Energy(npts)
        self.records, self.failures = [], []
        self.eps_n = asm.strains(self.q)
        self.de_last = self.de_prev = np.zeros((3, npts))
        self.ds_last = np.zeros((2, npts))   # the last step's stress increments (MPa)
        self.tau_last = 0.0           # the last step's increment of the current control
        self.track = Peak()
        self.factorizations = self.corrections = 0
        self.trusted = True
        self.jump_work = self.damping_work = 0.0
        self.evaluations = self.over_run = 0
        self.step = 0
        self.corrected = False        # the last step was kept by its early corrections

    def softening(self) -> bool:
        """On the softening branch: past the peak and below ``softening_below`` x it (at the
        committed load: the next step's start)."""
        return self.passed_peak and self.lam < self.ix.softening_below * self.peak

    @property
    def weight_all(self) -> np.ndarray | None:
        """The (n_dofs,) factors of the out-of-balance measure of the branch the next step
        starts on (None: each DOF's residual as it is)."""
        return self.weights[self.softening()][0]

    @property
    def weight(self) -> np.ndarray | None:
        """``weight_all`` at the free DOFs."""
        return self.weights[self.softening()][1]

    # ---- predict and solve; accept, shorten or take a passage (docs/solvers.md, "IMPL-EX's
    # step": why each rule, measured)
    def attempt(self) -> _Step:
        system, ix, fh = self.system, self.ix, self.fh
        asm = system.assembler
        free = asm.free
        q, lam, tau, c, floor = self.q, self.lam, self.tau, self.c, self.floor
        scale = max(self.peak, floor)
        min_tau = self.min_tau = ix.min_step * (self.first if self.step > 0 else tau)
        last_err = np.inf
        # inside a run of marked steps past the peak the alternating points answer with
        # their chords (two-step cycles of points switching branch)
        softening = self.softening()
        chord = (chords(system, self.de_last, self.de_prev, self.ds_last, ix.min_stiffness)
                 if ix.chord or (ix.chord_after > 0 and softening
                                and self.over_run >= ix.chord_after)
                 else None)
        r_n = self.f_n[free] - lam * fh           # the last step's out-of-balance
        carry = (1 - ix.feedback) * r_n if ix.feedback < 1 else None
        tried_first = False           # the corrections-first attempt (once a step)
        self.corrected = False
        while True:
            # after a marked step the last increment is no guide: no extrapolation
            r = (tau / self.tau_last if self.tau_last > 0 and ix.extrapolate and self.trusted
                 else 0.0)
            t = linear_step(system, q, lam, extrapolated(self.eps_n, self.de_last,
                                                         self.de_prev, r,
                                                         ix.extrapolate_growth),
                            tau, c, scale, floor, carry, ix.min_stiffness, chord=chord,
                            weight=self.weight)
            Dq, zero = t.Dq, t.zero
            self.factorizations += 1
            # past the peak a plateau step's error hardly depends on its length: its
            # corrections come before any shortening
            if (not tried_first and ix.corrections_first and softening and t.err > ix.tolerance
                    and np.isfinite(t.err)
                    and (self.trusted or self.over_run >= OVER_RUN_CORRECTED)):
                tried_first = True
                best = correct(system, t, c, ix, scale, floor, chord, self.weight)
                self.factorizations += best.factorizations
                self.corrections += best.factorizations
                if best.err <= ix.tolerance:
                    t, zero = best, None
                    self.corrected = True
                    break
            err = t.err
            if (err <= ix.tolerance or tau <= min_tau * (1 + 1e-12) or not np.isfinite(err)
                    or err > HELPS * last_err):
                break      # in tolerance, at the shortest step, or shortening did not help
            last_err = err
            # the out-of-balance grows about as tau^2 (first-order scheme, a smooth path)
            tau = max(min_tau, tau * max(MOST_CUT, SAFETY * np.sqrt(ix.target / err)))
        self.tau = tau
        if (t.err > ix.tolerance or not np.isfinite(t.err)) and r > 0:
            # the extrapolation may be what failed: the same step linearised at the
            # committed state
            alt = linear_step(system, q, lam, self.eps_n, tau, c, scale, floor, carry,
                              ix.min_stiffness, chord=chord, weight=self.weight)
            self.factorizations += 1
            if alt.err < t.err or not np.isfinite(t.err):
                t, Dq, zero = alt, alt.Dq, alt.zero
        # after one marked step corrections are skipped unless the step is over `diverged`;
        # after two or more in a row they are not
        if (t.err > ix.correct_above and np.isfinite(t.err) and zero is not None
                and (self.trusted or self.over_run >= OVER_RUN_CORRECTED
                     or ix.correct_after_jump or t.err > ix.diverged)):
            # a few secant iterations on the full law (each one factorization), the branch
            # taken at the iterate: cheaper than the shorter steps that would be needed
            t = correct(system, t, c, ix, scale, floor, chord, self.weight)
            self.factorizations += t.factorizations
            self.corrections += t.factorizations
            zero = None                   # the corrections' error is all the step's
        passage = None
        # a step over `diverged` has no equilibrium near it; so, optionally, has the
        # `stuck_steps`-th in a row over the tolerance after the peak (off by default)
        stuck = (ix.stuck_steps > 0 and self.passed_peak and t.err > ix.tolerance
                 and self.over_run + 1 >= ix.stuck_steps)
        if (np.isfinite(t.err) and (t.err > ix.diverged or stuck) and self.masses is not None
                and asm.size == 1):
            t = dynamic_passage(self, q, lam, t.q, t.err, scale, floor)
            passage = t.passage
        err = t.err
        if not np.isfinite(err) or err > ix.diverged:
            # no balance to mark any more, and no passage to it: stop, keep what is sound
            raise SchemeStop(
                f"step {self.step + 1}: the step's solution is not finite" if not
                np.isfinite(err) else f"step {self.step + 1}: out of balance {err:.0%} of "
                "the peak force after corrections"
                + (" and a dynamic passage" if passage is not None else "")
                + ": the path diverged (incomplete)")
        own = err
        if self.passed_peak and zero is not None and passage is None:
            own = min(err, own_error(system, q, lam, zero, r_n, t.f_int, t.lam, scale, floor,
                                     self.weight))
        t.Dq, t.passage = Dq, passage
        return _Step(t, own)

    # ---- book the step: energies, the marks, the history
    def commit(self, accepted: _Step) -> StepRecord:
        system, ix = self.system, self.ix
        model, asm = system.model, system.assembler
        f_hat = model.load_direction
        q, lam, energy = self.q, self.lam, self.energy
        s = accepted.trial
        passage, err = s.passage, s.err
        jump = err > ix.tolerance or passage is not None
        # a step across the law's jump at an opening crack, in balance: marked, its
        # out-of-balance work booked as jump work, its extrapolation kept (the jump is the
        # law's, not the step's); any rank's opening marks the step on all
        opening = (ix.mark_openings and not jump
                   and asm.sum_over_ranks(float(opened_losing_shear(
                       system.state, s.res.state, ix.opening_shear))) > 0)
        jump = jump or opening
        self.step += 1
        step = self.step
        if opening:
            self.failures.append((step, "implex: a cracked facet opened from compression and "
                                        "lost its shear (a jump of the law)"))
        if passage is not None:
            self.failures.append((step, f"implex: no equilibrium near the step; a dynamic "
                                        f"passage of {passage.steps} explicit steps at a "
                                        f"fixed platen (damping work "
                                        f"{passage.damping_work:.3g} N mm/mm)"))
        elif jump:
            self.failures.append((step, f"implex: out of balance {err:.1%} of the peak force "
                                        "after shorter steps and corrections (a jump)"))
        committed = Committed(s.q, s.lam, s.f_int, s.res.state)
        before = energy.external - energy.internal
        saved = snapshot_energy(energy)
        if passage is None:
            account(energy, system, committed, q, lam, self.f_n, f_hat)
        # the work the out-of-balance force did in the step: a step in balance whose cells
        # moved far (a fragment released) is a jump too (a passage's work is booked already)
        residual_work = energy.external - energy.internal - before
        if (passage is None and not jump
                and abs(residual_work) > ix.energy_tolerance * abs(energy.external)):
            jump = True
            self.failures.append((step, f"implex: the out-of-balance did "
                                        f"{residual_work:.3g} N mm/mm of work in one step "
                                        "(a jump)"))
        if jump and passage is None:
            # the facets' work across a jump along the law, not the trapezoid; what is left
            # over is what the jump released (explicit dynamics: kinetic energy, damping)
            energy = self.energy = snapshot_energy(saved)        # the sums before this step
            account_path(energy, system, committed, q, lam, f_hat)
            self.jump_work += energy.external - energy.internal - before
        elif not self.trusted and passage is None:
            # the step after a marked one: the out-of-balance the marked step left does its
            # work here, -1/2 r_n . Dq of the trapezoid, while this step corrects it; that
            # is what the jump released, booked with it (the step's own share stays in the
            # residual)
            free = asm.free
            r_n = self.f_n[free] - lam * self.fh
            self.jump_work += -0.5 * float(r_n @ (s.q[free] - q[free]))
        self.trusted = not jump or opening
        self.over_run = self.over_run + 1 if err > ix.tolerance and passage is None else 0
        eps_new = asm.strains(s.q)
        new = s.res.state
        self.ds_last = np.array([new.sigma_N - system.state.sigma_N,
                                 new.sigma_T - system.state.sigma_T])
        self.de_prev, self.de_last = self.de_last, np.array(eps_new) - np.array(self.eps_n)
        self.eps_n = eps_new
        self.q, self.lam, self.f_n = s.q, s.lam, s.f_int
        system.state = s.res.state
        self.Dq = s.Dq
        report = self.report
        return StepRecord(
            step=step, force=s.lam, displacement=float(f_hat @ s.q),
            gauge=float(report @ s.q) if report is not None else 0.0,
            external_work=energy.external, internal_work=energy.internal,
            elastic_energy=stored_energy(system, s.q),
            dissipated_tension=asm.sum_over_ranks(energy.tension.sum()),
            dissipated_compression=asm.sum_over_ranks(energy.compression.sum()),
            iterations=1, control=self.control if step > 1 else "displacement",
            step_length=self.tau, jump=jump, viscous=self.damping_work,
            out_of_balance=err, step_error=accepted.own, corrected=self.corrected,
            jump_work=self.jump_work)

    # ---- the next step: the control, and its length from this step's error
    def next_length(self, rec: StepRecord) -> None:
        ix, err, tau, min_tau = self.ix, rec.out_of_balance, self.tau, self.min_tau
        if self.passed_peak and np.isfinite(rec.step_error):
            err = rec.step_error           # past the peak: the step's own error (attempt)
        if self.step == 1:                # from the first event on, the run's own control
            self.c = self.c_ctrl
        self.tau_last = float(self.c @ self.Dq)
        if self.step == 1:
            self.tau = self.first
        else:
            factor = step_factor(ix, err, tau, min_tau, self.passed_peak, self.softening(),
                                 self.corrected)
            self.tau = min(max(tau * factor, min_tau), ix.max_growth * self.first)
        # nothing to extrapolate from a step that went back
        self.tau_last = max(self.tau_last, 0.0)
        return None

    def result(self, stop: str, complete: bool, wall: float) -> PathResult:
        return PathResult(self.records, stop, self.failures, self.step + self.corrections,
                          self.factorizations, wall, self.q, complete=complete,
                          evaluations=self.evaluations)


Scheme = ImplexScheme
