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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .energy import (
    Committed,
    Energy,
    account,
    account_path,
    elastic_energy,
    snapshot_energy,
)
from .implex_law import (
    balance_weights,
    chords,
    correct,
    extrapolated,
    linear_step,
    opened_losing_shear,
    own_error,
)
from .implex_passage import dynamic_passage
from .static import System, respond, solve_free
from .stepping import SchemeStop, restore, run_steps

# the loop's state between two steps: what a checkpoint keeps, a resumed run restores
IMPLEX_LOOP = ("q", "lam", "f_n", "energy", "records", "failures", "eps_n", "de_last",
               "de_prev", "ds_last", "tau_last", "tau", "c", "peak", "passed_peak",
               "factorizations", "corrections", "trusted", "jump_work", "step", "gauge",
               "damping_work", "evaluations", "over_run", "corrected", "state")


@dataclass(frozen=True)
class ImplexSettings:
    """Step control of the IMPL-EX scheme (tolerances x the largest platen force so far)."""

    tolerance: float = 0.01          # out-of-balance a step may leave (unmarked)
    target: float = 0.002            # the step length aims at this out-of-balance
    grow: float = 2.0                # at most x this per step
    min_step: float = 0.05           # x the control's first step: below it, a jump
    max_growth: float = 50.0         # step <= this x the control's first step
    corrections: int = 3             # secant iterations on the full law (a factorization each)
    correct_above: float = 0.003     # ... where a step's out-of-balance is over this
    correct_after_jump: bool = False  # ... also on a step that follows a marked one
    feedback: float = 0.5            # share of the last step's out-of-balance a step corrects
    energy_tolerance: float = 0.002  # a step's out-of-balance work, x the external work
    min_stiffness: float = 3e-4      # x E0: a least facet stiffness of a step's matrix (0: off)
    diverged: float = 0.1            # out-of-balance at which a step takes a dynamic passage
    stuck_steps: int = 0             # > 0: or the n-th in a row over the tolerance (off)
    passage_strain: float = 10.0     # a passage's start: facet strain increments <= this x
    #                                  sigma_t / E0 along the failed step
    extrapolate: bool = True         # the branch taken at the extrapolated strains
    extrapolate_growth: float = 1.0  # ... with the growth of a point's increments, at most
    #                                  this x the first-order increment (0: off; docs/solvers.md)
    chord: bool = False              # points whose last two increments alternate answer
    #                                  with the chord of their last increment (off:
    #                                  docs/solvers.md, "Chords for alternating points")
    softening_below: float = 0.9     # past the peak and below this x it (a 2 % drop can be
    #                                  a dip before the peak), the next three rules act:
    softening_target: float = 0.008  # ... the step length aims at this out-of-balance
    chord_after: int = 3             # > 0: ... on a step after this many marked in a row
    corrections_first: bool = True   # a step over the tolerance takes its corrections before
    #                                  any shortening, kept at its length if they bring it
    #                                  within
    grow_corrected: float = 1.5      # the next step after a step so kept: x at least this
    mark_openings: bool = True       # a step in which a cracked facet opens from compression
    #                                  and loses its shear (docs/theory.md, "Friction's shear
    #                                  at an opening crack") is marked (docs/solvers.md,
    #                                  "Marking the steps that cross the law's jump")
    opening_shear: float = 1.0       # MPa: ... a committed |sigma_T| over this, after the step
    #                                  under 0.2 x it
    balance: str = "dofs"            # the out-of-balance measure: "dofs" (each DOF's residual,
    #                                  a cell's moment in N mm/mm) or "forces" (the moments
    #                                  over the cells' radii of gyration; docs/solvers.md,
    #                                  "The out-of-balance of the rotations")
    softening_balance: str = "forces"  # ... on the softening branch (the rules above)


def implex_path(system: System, settings, height: float, width: float,
                gauge: np.ndarray | None = None, lateral: np.ndarray | None = None,
                on_step: Callable | None = None, on_checkpoint: Callable | None = None,
                resume: dict | None = None, masses: np.ndarray | None = None):
    """Trace the load path with IMPL-EX steps; ``settings`` is a driver.PathSettings (its
    ``implex`` field holds the step control). Returns a driver.PathResult. on_checkpoint and
    resume: as driver.follow_path's (the loop's state is IMPLEX_LOOP). masses: the cells'
    lumped masses, for dynamic passages where a step finds no equilibrium (else such a run
    stops as diverged)."""
    scheme = ImplexScheme(system, settings, height, width, gauge, lateral, masses)
    if resume is not None:
        restore(scheme, resume)
    return run_steps(scheme, settings, height, width, on_step, on_checkpoint)


@dataclass
class _Step:
    """An accepted IMPL-EX step before it is booked: the new displacements, load, internal
    force, the full law's response there, its error, its increment of the free DOFs, the
    dynamic passage it took (or None) and its own error (what its length is judged by)."""

    q: np.ndarray
    lam: float
    f_int: np.ndarray
    res: object
    err: float
    Dq: np.ndarray
    passage: object = None
    own: float = float("nan")


class ImplexScheme:
    """IMPL-EX steps behind the step interface of stepping.py."""

    LOOP = IMPLEX_LOOP

    def __init__(self, system: System, settings, height: float, width: float,
                 gauge: np.ndarray | None, lateral: np.ndarray | None,
                 masses: np.ndarray | None):
        self.system, self.settings, self.height, self.masses = system, settings, height, masses
        self.ix: ImplexSettings = settings.implex
        model, asm = system.model, system.assembler
        self.fh = fh = model.load_direction[asm.free]
        self.report = lateral if lateral is not None else gauge
        self.max_steps = settings.max_steps
        npts = len(system.points)
        self.q, self.lam = np.zeros(model.n_dofs), 0.0
        self.f_n = np.zeros(model.n_dofs)
        respond(system, self.q)
        dq_unit = solve_free(system, fh)
        dq_unit /= float(fh @ dq_unit)
        self.control = control = settings.control
        if control not in ("displacement", "indirect"):
            raise ValueError(f"scheme = 'implex' needs control = 'displacement' or "
                             f"'indirect', not {control!r}")
        if control == "indirect":
            if gauge is None:
                raise ValueError("indirect control needs a gauge")
            if float(gauge[asm.free] @ dq_unit) < 0:
                gauge = -gauge
        self.gauge = gauge
        self.c_ctrl = fh if control == "displacement" else gauge[asm.free]
        tau0 = settings.initial_strain_step * height
        # the control's first step (its unit)
        self.first = tau0 * abs(float(self.c_ctrl @ dq_unit))
        from .driver import _first_event

        event = _first_event(system, dq_unit, asm.free, model.n_dofs)
        self.tau = (min(event, settings.max_axial_strain * height) if np.isfinite(event)
                    else tau0)
        self.c = fh
        self.floor = 1e-3 * model.params.sigma_t * width
        # the out-of-balance measures' factors, all DOFs and the free ones (None: as they
        # are), before the softening branch and on it
        self.weights = {}
        for softening, measure in ((False, self.ix.balance), (True, self.ix.softening_balance)):
            w = balance_weights(system, measure)
            self.weights[softening] = (w, None if w is None else w[asm.free])
        self.energy = Energy(npts)
        self.records, self.failures = [], []
        self.eps_n = asm.strains(self.q)
        self.de_last = self.de_prev = np.zeros((3, npts))
        self.ds_last = np.zeros((2, npts))   # the last step's stress increments (MPa)
        self.tau_last = 0.0           # the last step's increment of the current control
        self.peak, self.passed_peak = 0.0, False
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

    # ---- predict and solve; accept, shorten or take a passage
    def attempt(self) -> _Step:
        system, ix, fh = self.system, self.ix, self.fh
        asm = system.assembler
        free = asm.free
        q, lam, tau, c, floor = self.q, self.lam, self.tau, self.c, self.floor
        scale = max(self.peak, floor)
        min_tau = self.min_tau = ix.min_step * (self.first if self.step > 0 else tau)
        last_err = np.inf
        # inside a run of marked steps past the peak the alternating points answer with
        # their chords: such runs are two-step cycles of points switching branch (without
        # it, with the corrections first, two paper specimens booked -56 % and -17 % of
        # their external work as jump work in runs of 3345 and 4253 marked steps)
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
            q_new, lam_new, f_new, res, err, Dq, zero = linear_step(
                system, q, lam, extrapolated(self.eps_n, self.de_last, self.de_prev, r,
                                            ix.extrapolate_growth), tau,
                c, scale, floor, carry, ix.min_stiffness, chord=chord, weight=self.weight)
            self.factorizations += 1
            # past the peak the error of a plateau step hardly depends on its length (a
            # paper circles specimen at 0.48 x peak: 1.0-1.6 % for 0.25-16 x the step,
            # 0.08 % after three corrections at any of them), so its corrections come
            # before any shortening: a long step and a few corrections cost less than many
            # short ones (docs/solvers.md, "Corrections first")
            if (not tried_first and ix.corrections_first and softening and err > ix.tolerance
                    and np.isfinite(err) and (self.trusted or self.over_run >= 2)):
                tried_first = True
                *best, n = correct(system, q_new, lam_new, f_new, res, err, c, ix, scale,
                                   floor, chord, self.weight)
                self.factorizations += n
                self.corrections += n
                if best[4] <= ix.tolerance:
                    q_new, lam_new, f_new, res, err = best
                    zero = None
                    self.corrected = True
                    break
            if (err <= ix.tolerance or tau <= min_tau * (1 + 1e-12) or not np.isfinite(err)
                    or err > 0.8 * last_err):
                break      # in tolerance, at the shortest step, or shortening did not help
            last_err = err
            # the out-of-balance grows about as tau^2 (first-order scheme, a smooth path)
            tau = max(min_tau, tau * max(0.2, 0.9 * np.sqrt(ix.target / err)))
        self.tau = tau
        if (err > ix.tolerance or not np.isfinite(err)) and r > 0:
            # the extrapolation may be what failed (a snap-back's last increment is large
            # against its control step): the same step linearised at the committed state
            alt = linear_step(system, q, lam, self.eps_n, tau, c, scale, floor, carry,
                              ix.min_stiffness, chord=chord, weight=self.weight)
            self.factorizations += 1
            if alt[4] < err or not np.isfinite(err):
                q_new, lam_new, f_new, res, err, Dq, zero = alt
        # after one marked step, where the law's jumps leave errors that no iteration
        # removes, corrections are skipped unless the step is over `diverged` (measured on a
        # paper circles specimen: to 20 % post-peak 4030 factorizations against 7616, the
        # same peak); after two or more in a row they are not (skipped there too, a paper
        # ellipses_2 specimen sat in a 2-4 step cycle of 1.6-2.0 % for 4000 steps)
        if (err > ix.correct_above and np.isfinite(err) and zero is not None
                and (self.trusted or self.over_run >= 2 or ix.correct_after_jump
                     or err > ix.diverged)):
            # a few secant iterations on the full law (each one factorization), the branch
            # taken at the iterate: cheaper than the shorter steps that would be needed
            q_new, lam_new, f_new, res, err, n = correct(system, q_new, lam_new, f_new, res,
                                                          err, c, ix, scale, floor, chord,
                                                          self.weight)
            self.factorizations += n
            self.corrections += n
            zero = None                   # the corrections' error is all the step's
        passage = None
        # a step over `diverged` has no equilibrium near it; so, optionally, has the
        # `stuck_steps`-th in a row over the tolerance after the peak (off by default:
        # measured, it took a paper circles specimen to 20 % post-peak in 2322 steps instead
        # of 2729 and 84 s instead of 234 s, where 760 steps sat at 1.8 %, but it put a
        # 30 x 60 mm specimen onto a branch that regained 0.99 x its peak out to 2 % strain,
        # from either start of the passage)
        stuck = (ix.stuck_steps > 0 and self.passed_peak and err > ix.tolerance
                 and self.over_run + 1 >= ix.stuck_steps)
        if (np.isfinite(err) and (err > ix.diverged or stuck) and self.masses is not None
                and asm.size == 1):
            # (a fragment released: marking it and going on once ran a paper specimen's
            # load to 3.4 x its peak)
            q_new, lam_new, f_new, res, err, passage = dynamic_passage(
                self, q, lam, q_new, err, scale, floor)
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
            own = min(err, own_error(system, q, lam, zero, r_n, f_new, lam_new, scale, floor,
                                     self.weight))
        return _Step(q_new, lam_new, f_new, res, err, Dq, passage, own)

    # ---- book the step: energies, the marks, the history
    def commit(self, s: _Step):
        from .driver import StepRecord

        system, ix = self.system, self.ix
        model, asm = system.model, system.assembler
        f_hat = model.load_direction
        q, lam, energy = self.q, self.lam, self.energy
        passage, err = s.passage, s.err
        jump = err > ix.tolerance or passage is not None
        # a step across the law's jump at an opening crack, in balance: marked, its
        # out-of-balance work booked as jump work, its extrapolation kept (the jump is the
        # law's, not the step's)
        # (each rank sees its own points: any rank's opening marks the step on all)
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
        # moved far (a fragment released) is a jump too (measured: one such step held 6 %
        # of a specimen's external work)
        # (a passage's work is booked already: the step's along the law, the damping's)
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
        stored = asm.sum_over_ranks(elastic_energy(system, system.state).sum())
        report = self.report
        rec = StepRecord(step, s.lam, float(f_hat @ s.q),
                         float(report @ s.q) if report is not None else 0.0,
                         energy.external, energy.internal, stored,
                         asm.sum_over_ranks(energy.tension.sum()),
                         asm.sum_over_ranks(energy.compression.sum()),
                         1, self.control if step > 1 else "displacement", self.tau, jump,
                         self.damping_work)
        rec.out_of_balance = err
        rec.step_error = s.own
        rec.corrected = self.corrected
        rec.jump_work = self.jump_work
        return rec

    # ---- the next step: the control, and its length from this step's error
    def next_length(self, rec) -> None:
        ix, err, tau, min_tau = self.ix, rec.out_of_balance, self.tau, self.min_tau
        if self.passed_peak and np.isfinite(rec.step_error):
            err = rec.step_error           # past the peak: the step's own error (attempt)
        self.peak = max(self.peak, self.lam)
        self.passed_peak = self.passed_peak or self.lam < 0.98 * self.peak
        if self.step == 1:                # from the first event on, the run's own control
            self.c = self.c_ctrl
        self.tau_last = float(self.c @ self.Dq)
        if self.step == 1:
            self.tau = self.first
        else:
            # grow below the target, hold between it and the tolerance, else halve; near
            # the shortest step an error over the target is not the step's (shorter
            # ones leave as much: measured, 35 % of the steps of a paper specimen sat there;
            # halving after each marked step there held two paper specimens at the shortest
            # step for 10 000-17 000 steps), so the step grows out of it
            # (past the peak an error within the target never shortens the next step:
            # 0.9 sqrt(target / err) < 1 just below it held a paper circles specimen at the
            # shortest step for 1288 of its 6677 steps; before it, that rule biased a small
            # specimen's peak by +1.3 %)
            # on the softening branch the error a step's corrections leave hardly depends on
            # its length (it comes from points switching branch, not from the linearisation),
            # so the step aims at a looser target there: aiming at `target` held the steps
            # short for no smaller error (docs/solvers.md, "A looser target on the softening
            # branch")
            softening = self.softening()
            target = ix.softening_target if softening else ix.target
            if err <= target:
                factor = ix.grow if err <= 0 else min(ix.grow, 0.9 * np.sqrt(target / err))
                if self.passed_peak:
                    factor = max(factor, 1.5 if tau < 4 * min_tau else 1.0)
            elif tau < 4 * min_tau:
                factor = 1.5
            else:
                # a marked step halves the next before the peak (holding it there biased a
                # small specimen's peak by +1.8 %); after it, where the law's jumps leave
                # errors no step removes, it holds (halving: 4766 steps against 1609 to 20 %
                # post-peak on a paper circles specimen)
                factor = 1.0 if err <= ix.tolerance or self.passed_peak else 0.5
            if self.corrected and err <= ix.tolerance:
                # the corrections stop at the target, so the error of a step they kept sits
                # just under it and would hold the step: it grows (the plateau steps of the
                # paper specimens stayed at a median 0.6-3 x the first step without this)
                factor = max(factor, ix.grow_corrected)
            self.tau = min(max(tau * factor, min_tau), ix.max_growth * self.first)
        # nothing to extrapolate from a step that went back
        self.tau_last = max(self.tau_last, 0.0)
        return None

    def result(self, stop: str, complete: bool, wall: float):
        from .driver import PathResult

        out = PathResult(self.records, stop, self.failures, self.step, self.factorizations,
                         wall, self.q)
        out.complete = complete
        out.iterations = self.step + self.corrections
        out.evaluations = self.evaluations
        return out
