"""IMPL-EX steps: about one factorization and one linear solve per load step (Oliver, Huespe
& Cante 2008), every step checked against the full law (docs/solvers.md, "Step schemes").

Within a step each computational point answers with a stress linear in its strains,
s~(e) = s0 + S (e - e_n) (``linear_law``): its branch and slope taken at the extrapolated
strains e* = e_n + r De_n (r = this step / the last; e_n where the point's last two
increments alternate): the secant of the extrapolated damage on the tensile boundary, the
elastic stiffness inside it, the secant to the boundary at an open gap, the law's consistent
tangent in compression and friction. The step's problem K(S) Dq = (lambda + Dl) f_hat -
f~(q_n) + (1 - feedback) R_n, c . Dq = tau, is one factorization and two solves, the
constraint met exactly (R_n: the last step's out-of-balance of the full law).

After the solve the full law is evaluated from the committed state and committed. Its
out-of-balance ||f_int - lambda f_hat||_inf over the free DOFs, relative to the largest load
so far, is the step's error: over ``tolerance`` the step is shortened while that helps (to
``min_step`` x the control's first step) and tried once without extrapolation; over
``correct_above`` a few secant iterations on the full law follow; a step still over the
tolerance, or whose out-of-balance did more than ``energy_tolerance`` of the external work,
is accepted *marked* (``jump``) with its work booked as ``jump_work``, never silently.

Controls: the first step in displacement control to the first facet's strength, then
``displacement`` or ``indirect`` (a gauge, e.g. the lateral expansion of a compressed
specimen, which grows monotonically through snap-backs).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ..mechanics.facet_law import TensionConstants, tensile_boundary
from ..mechanics.model import TANGENT_FLOOR, evaluate
from .energy import (
    Committed,
    Energy,
    account,
    account_path,
    elastic_energy,
    snapshot_energy,
)
from .explicit_dynamics import relax
from .linear import SolverError
from .static import System, respond, solve_free

# the loop's state between two steps: what a checkpoint keeps, a resumed run restores
IMPLEX_LOOP = ("q", "lam", "f_n", "energy", "records", "failures", "eps_n", "de_last",
               "de_prev", "tau_last", "tau", "c", "peak", "passed_peak", "factorizations",
               "corrections", "trusted", "jump_work", "step", "gauge", "damping_work",
               "evaluations", "over_run", "state")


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


def linear_law(system: System, eps_star, min_stiffness: float = 0.0):
    """The step's linear law s~(e) = s0 + S (e - e_n) at this rank's points, its branch and
    slope taken at the extrapolated strains e* = eps_star (e_N, e_T, e_V at this rank's
    points): (s0 (p, 2), S (p, 2, 3)).

    In compression S is the law's consistent tangent at e* (elastic, pore collapse, sliding
    friction). In tension, where e* lies on the tensile boundary, s~ is the secant
    k* (e_N, alpha (e_T - slip)) with k* = sigma / eps at e*: IMPL-EX's extrapolated
    damage, which keeps S positive through softening; inside it, the elastic stiffness."""
    model, pts = system.model, system.points
    p = model.params
    a = p.alpha
    eps = eps_star
    res = evaluate(model, eps, system.state, pts, "consistent")
    S = res.tangent.copy()
    st = res.state
    const = TensionConstants(model.const.sigma_t[pts], model.const.H_t[pts])
    eT = st.eps_T - st.eps_T_slip
    s_eff = np.sqrt(st.sigma_N**2 + st.sigma_T**2 / a)
    e_eff = np.sqrt(st.eps_N**2 + a * eT**2)
    # the boundary as the law has it at e*: omega of the strain (18), eps_max of the
    # maxima (28), and the k_t rule
    omega = np.arctan2(np.maximum(st.eps_N, 0.0), np.sqrt(a) * np.abs(eT))
    eps_max = np.sqrt(st.eps_N_max**2 + a * st.eps_T_max**2)
    sbt = tensile_boundary(p, const.sigma_t, const.H_t, omega, eps_max)[0]
    closed = e_eff <= p.k_t * (eps_max - sbt / p.E0)
    ten = ~model.platen_point[pts] & (st.eps_N > 0)
    live = ten & ~closed & (sbt > 0) & (e_eff > 1e-14)
    soft = live & (s_eff >= (1 - 1e-6) * sbt)
    # inside the boundary with a stress: the elastic stiffness of the effective-stress
    # predictor (the consistent tangent of (19)-(20) turns indefinite as omega changes);
    # at zero stress (an open gap) the secant to the boundary, the stiffness it reloads to
    inside = live & ~soft & (s_eff > 0)
    gap = live & ~soft & ~inside
    floor = TANGENT_FLOOR * p.E0
    kk = np.zeros(len(pts))                 # closed by k_t, or no boundary: the floor only
    kk[soft] = s_eff[soft] / e_eff[soft]
    kk[inside] = p.E0
    kk[gap] = np.minimum(p.E0, sbt[gap] / e_eff[gap])
    S[ten] = 0.0
    S[ten, 0, 0] = kk[ten] + floor
    S[ten, 1, 1] = a * (kk[ten] + floor)
    k = kk[soft]
    # the linear law from the committed state: s~(e_n) = s_n, except on the softening
    # boundary, where it is the secant k (e_N, alpha (e_T - slip)) through the origin
    old = system.state
    s0 = np.stack([old.sigma_N, old.sigma_T], axis=-1)
    s0[soft, 0] = k * old.eps_N[soft]
    s0[soft, 1] = a * k * (old.eps_T[soft] - st.eps_T_slip[soft])
    if min_stiffness > 0:
        # a fragment held only by wide-open or sliding facets has ~no stiffness and moves
        # far under a small residual: steps a little longer than the shortest came out
        # 20-2000 % out of balance, and plateaus took thousands of shortest steps
        # (measured on 4 paper specimens to 20 % post-peak: 32 840 steps without a floor,
        # one run at the 20 000-step cap; 6371 with 1e-4 E0, 5207 with 3e-4, 4233 with
        # 1e-3). The matrix only: the law, and so every check, is untouched. 1e-3 E0 sent
        # a 40 x 80 mm specimen onto its brittle branch at one target and not at the
        # halved one (tests/test_schemes.py); 3e-4 E0 did not
        inner = ~model.platen_point[pts]
        S[inner, 0, 0] = np.maximum(S[inner, 0, 0], min_stiffness * p.E0)
        S[inner, 1, 1] = np.maximum(S[inner, 1, 1], min_stiffness * a * p.E0)
    return s0, S


def implex_path(system: System, settings, height: float, width: float,
                gauge: np.ndarray | None = None, lateral: np.ndarray | None = None,
                on_step: Callable | None = None, on_checkpoint: Callable | None = None,
                resume: dict | None = None, masses: np.ndarray | None = None):
    """Trace the load path with IMPL-EX steps; ``settings`` is a driver.PathSettings (its
    ``implex`` field holds the step control). Returns a driver.PathResult. on_checkpoint and
    resume: as driver.follow_path's (the loop's state is IMPLEX_LOOP). masses: the cells'
    lumped masses, for dynamic passages where a step finds no equilibrium (else such a run
    stops as diverged)."""
    from .driver import PathResult, StepRecord, _first_event, out_of_time, target_reached

    ix: ImplexSettings = settings.implex
    t_start = time.perf_counter()
    model, asm = system.model, system.assembler
    p, f_hat, free = model.params, model.load_direction, asm.free
    fh = f_hat[free]
    report = lateral if lateral is not None else gauge
    npts = len(system.points)
    q, lam = np.zeros(model.n_dofs), 0.0
    f_n = np.zeros(model.n_dofs)
    respond(system, q)
    dq_unit = solve_free(system, fh)
    dq_unit /= float(fh @ dq_unit)
    control = settings.control
    if control not in ("displacement", "indirect"):
        raise ValueError(f"scheme = 'implex' needs control = 'displacement' or 'indirect', "
                         f"not {control!r}")
    if control == "indirect":
        if gauge is None:
            raise ValueError("indirect control needs a gauge")
        if float(gauge[free] @ dq_unit) < 0:
            gauge = -gauge
    c_ctrl = fh if control == "displacement" else gauge[free]
    tau0 = settings.initial_strain_step * height
    first = tau0 * abs(float(c_ctrl @ dq_unit))      # the control's first step (its unit)
    event = _first_event(system, dq_unit, free, model.n_dofs)
    tau = min(event, settings.max_axial_strain * height) if np.isfinite(event) else tau0
    c = fh
    floor = 1e-3 * p.sigma_t * width
    energy = Energy(npts)
    records, failures = [], []
    eps_n = model.kin.strains(q, system.points)
    de_last = de_prev = np.zeros((3, npts))
    tau_last = 0.0                  # the last step's increment of the current control
    peak, passed_peak = 0.0, False
    factorizations = corrections = 0
    trusted = True
    jump_work = damping_work = 0.0
    evaluations = over_run = 0
    step = 0
    stop = f"maximum number of steps ({settings.max_steps}) reached"
    complete = True
    if resume is not None:
        (q, lam, f_n, energy, records, failures, eps_n, de_last, de_prev, tau_last, tau, c,
         peak, passed_peak, factorizations, corrections, trusted, jump_work, step, gauge,
         damping_work, evaluations, over_run, system.state) = (resume[k] for k in IMPLEX_LOOP)
    while step < settings.max_steps:
        if why := out_of_time(settings, t_start):
            stop, complete = why, False
            break
        scale = max(peak, floor)
        min_tau = ix.min_step * (first if step > 0 else tau)
        last_err = np.inf
        while True:
            # after a marked step the last increment is no guide: no extrapolation
            r = tau / tau_last if tau_last > 0 and ix.extrapolate and trusted else 0.0
            carry = (1 - ix.feedback) * (f_n[free] - lam * fh) if ix.feedback < 1 else None
            q_new, lam_new, f_new, res, err, Dq = _linear_step(
                system, q, lam, _extrapolated(eps_n, de_last, de_prev, r), tau, c, scale,
                floor, carry, ix.min_stiffness)
            factorizations += 1
            if (err <= ix.tolerance or tau <= min_tau * (1 + 1e-12) or not np.isfinite(err)
                    or err > 0.8 * last_err):
                break      # in tolerance, at the shortest step, or shortening did not help
            last_err = err
            # the out-of-balance grows about as tau^2 (first-order scheme, a smooth path)
            tau = max(min_tau, tau * max(0.2, 0.9 * np.sqrt(ix.target / err)))
        if (err > ix.tolerance or not np.isfinite(err)) and r > 0:
            # the extrapolation may be what failed (a snap-back's last increment is large
            # against its control step): the same step linearised at the committed state
            alt = _linear_step(system, q, lam, eps_n, tau, c, scale, floor, carry,
                               ix.min_stiffness)
            factorizations += 1
            if alt[4] < err or not np.isfinite(err):
                q_new, lam_new, f_new, res, err, Dq = alt
        # after a marked step, where the law's jumps leave errors that no iteration removes,
        # corrections are skipped unless the step is over `diverged` (measured on a paper
        # circles specimen: to 20 % post-peak 4030 factorizations against 7616, the same
        # peak, the energy residual +0.98 % against +1.12 %)
        if (err > ix.correct_above and np.isfinite(err)
                and (trusted or ix.correct_after_jump or err > ix.diverged)):
            # a few secant iterations on the full law (each one factorization), the branch
            # taken at the iterate: cheaper than the shorter steps that would be needed
            q_new, lam_new, f_new, res, err, n = _correct(system, q_new, lam_new, f_new, res,
                                                          err, c, ix, scale, floor)
            factorizations += n
            corrections += n
        passage = None
        # a step over `diverged` has no equilibrium near it; so, optionally, has the
        # `stuck_steps`-th in a row over the tolerance after the peak (off by default:
        # measured, it took a paper circles specimen to 20 % post-peak in 2322 steps instead
        # of 2729 and 84 s instead of 234 s, where 760 steps sat at 1.8 %, but it put a
        # 30 x 60 mm specimen onto a branch that regained 0.99 x its peak out to 2 % strain,
        # from either start of the passage)
        stuck = (ix.stuck_steps > 0 and passed_peak and err > ix.tolerance
                 and over_run + 1 >= ix.stuck_steps)
        if (np.isfinite(err) and (err > ix.diverged or stuck) and masses is not None
                and asm.size == 1):
            # (a fragment released: marking it and going on once ran a paper specimen's
            # load to 3.4 x its peak). The cells start from the committed state moved a
            # little along the failed step (the mechanism it found), the largest facet
            # strain increment at most `passage_strain`: the failed step's own solution
            # crushed facets (booked as -1278 x the external work of jump work on a paper
            # specimen, and committed as compaction history). Then they move dynamically
            # at that fixed platen to the next equilibrium (explicit_dynamics.relax), the
            # step's work booked along the law and the damping's in viscous_work
            dq = q_new - q
            de = np.abs(np.array(model.kin.strains(dq, system.points)[:2]))
            alpha = min(1.0, ix.passage_strain * p.sigma_t / p.E0 / max(
                -asm.sum_over_ranks(-float(de.max(initial=0.0)), op="min"), 1e-300))
            q_new = q + alpha * dq
            f_new, res = respond(system, q_new, "none")
            lam_new = float(f_new[free] @ fh) / float(fh @ fh)
            before = energy.external - energy.internal
            account_path(energy, system, Committed(q_new, lam_new, f_new, res.state), q,
                         lam, f_hat)
            jump_work += energy.external - energy.internal - before
            system.state = res.state
            passage = relax(system, q_new, f_new, masses, energy, scale, ix.target, height,
                            density=settings.dynamics.density)
            if passage.error <= ix.diverged:   # marked; the next steps correct the rest
                damping_work += passage.damping_work
                q_new, lam_new, f_new = passage.q, passage.lam, passage.f_int
                res = SimpleNamespace(state=passage.state)
                err = float(np.max(np.abs(f_new[free] - lam_new * fh))) / max(
                    scale, abs(lam_new), floor)
                evaluations += passage.steps
        if not np.isfinite(err) or err > ix.diverged:
            # no balance to mark any more, and no passage to it: stop, keep what is sound
            stop = (f"step {step + 1}: the step's solution is not finite" if not
                    np.isfinite(err) else f"step {step + 1}: out of balance {err:.0%} of the "
                    "peak force after corrections"
                    + (" and a dynamic passage" if passage is not None else "")
                    + ": the path diverged (incomplete)")
            complete = False
            break
        jump = err > ix.tolerance or passage is not None
        step += 1
        if passage is not None:
            failures.append((step, f"implex: no equilibrium near the step; a dynamic passage "
                                   f"of {passage.steps} explicit steps at a fixed platen "
                                   f"(damping work {passage.damping_work:.3g} N mm/mm)"))
        elif jump:
            failures.append((step, f"implex: out of balance {err:.1%} of the peak force "
                                   "after shorter steps and corrections (a jump)"))
        before = energy.external - energy.internal
        saved = snapshot_energy(energy)
        if passage is None:
            account(energy, system, Committed(q_new, lam_new, f_new, res.state), q, lam, f_n,
                    f_hat)
        # the work the out-of-balance force did in the step: a step in balance whose cells
        # moved far (a fragment released) is a jump too (measured: one such step held 6 %
        # of a specimen's external work)
        # (a passage's work is booked already: the step's along the law, the damping's)
        residual_work = energy.external - energy.internal - before
        if (passage is None and not jump
                and abs(residual_work) > ix.energy_tolerance * abs(energy.external)):
            jump = True
            failures.append((step, f"implex: the out-of-balance did {residual_work:.3g} "
                                   "N mm/mm of work in one step (a jump)"))
        if jump and passage is None:
            # the facets' work across a jump along the law, not the trapezoid; what is left
            # over is what the jump released (explicit dynamics: kinetic energy, damping)
            energy = snapshot_energy(saved)        # the sums before this step
            account_path(energy, system, Committed(q_new, lam_new, f_new, res.state), q, lam,
                         f_hat)
            jump_work += energy.external - energy.internal - before
        trusted = not jump
        over_run = over_run + 1 if err > ix.tolerance and passage is None else 0
        eps_new = model.kin.strains(q_new, system.points)
        de_prev, de_last = de_last, np.array(eps_new) - np.array(eps_n)
        eps_n = eps_new
        q, lam, f_n = q_new, lam_new, f_new
        system.state = res.state
        stored = asm.sum_over_ranks(elastic_energy(system, system.state).sum())
        rec = StepRecord(step, lam, float(f_hat @ q),
                         float(report @ q) if report is not None else 0.0,
                         energy.external, energy.internal, stored,
                         asm.sum_over_ranks(energy.tension.sum()),
                         asm.sum_over_ranks(energy.compression.sum()),
                         1, control if step > 1 else "displacement", tau, jump,
                         damping_work)
        rec.out_of_balance = err
        rec.jump_work = jump_work
        records.append(rec)
        if on_step is not None:
            on_step(rec, q, system.state)
        peak = max(peak, lam)
        passed_peak = passed_peak or lam < 0.98 * peak
        tau_last = float(c @ Dq)
        # next step: the control, and its length from this step's error
        if step == 1:
            c = c_ctrl
            tau_last = float(c @ Dq)
            tau = first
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
            if err <= ix.target:
                factor = ix.grow if err <= 0 else min(ix.grow, 0.9 * np.sqrt(ix.target / err))
                if passed_peak:
                    factor = max(factor, 1.5 if tau < 4 * min_tau else 1.0)
            elif tau < 4 * min_tau:
                factor = 1.5
            else:
                # a marked step halves the next before the peak (holding it there biased a
                # small specimen's peak by +1.8 %); after it, where the law's jumps leave
                # errors no step removes, it holds (halving: 4766 steps against 1609 to 20 %
                # post-peak on a paper circles specimen)
                factor = 1.0 if err <= ix.tolerance or passed_peak else 0.5
            tau = min(max(tau * factor, min_tau), ix.max_growth * first)
        tau_last = max(tau_last, 0.0)  # nothing to extrapolate from a step that went back
        reached = target_reached(settings, lam, peak, passed_peak, rec.displacement, height,
                                 rec.gauge / width)
        if reached:
            stop = reached
            break
        if on_checkpoint is not None:
            scope = {**locals(), "state": system.state}
            on_checkpoint({k: scope[k] for k in IMPLEX_LOOP})
    out = PathResult(records, stop, failures, step, factorizations,
                     time.perf_counter() - t_start, q)
    # the step cap is a safety stop, not a target: a run that hit it is incomplete
    out.complete = complete and not stop.startswith("maximum number of steps")
    out.iterations = step + corrections
    out.evaluations = evaluations
    return out


def _extrapolated(eps_n, de_last, de_prev, r: float):
    """e* = e_n + r De_n at the points whose last two increments (e_N, e_T) point the same
    way; e_n where they alternate (a point zig-zagging between two steps is no guide to the
    next one: extrapolating it feeds the oscillation)."""
    if r == 0.0:
        return eps_n
    steady = np.sum(de_last[:2] * de_prev[:2], axis=0) >= 0.0
    return tuple(e + r * np.where(steady, d, 0.0) for e, d in zip(eps_n, de_last))


def _linear_step(system: System, q, lam, eps_star, tau, c, scale, floor, carry=None,
                 min_stiffness: float = 0.0):
    """Solve the step's linear problem linearised at eps_star, K Dq = (lam + Dl) f_hat -
    f~(q_n), c . Dq = tau (one factorization, two solves), and evaluate the full law there:
    (q, lam, f_int, response, out-of-balance / scale, Dq)."""
    asm = system.assembler
    free = asm.free
    fh = system.model.load_direction[free]
    s0, S = linear_law(system, eps_star, min_stiffness)
    asm.tangent(S)
    f0 = asm.internal_force(s0[:, 0], s0[:, 1])
    rhs = lam * fh - f0[free]
    if carry is not None:
        rhs = rhs + carry
    a0 = solve_free(system, rhs)
    b = solve_free(system, fh)
    cb = float(c @ b)
    if abs(cb) < 1e-300:
        raise SolverError("implex: the control is blind to the load")
    Dl = (tau - float(c @ a0)) / cb
    Dq = a0 + Dl * b
    q_new = q.copy()
    q_new[free] += Dq
    f_new, res = respond(system, q_new, "none")
    lam_new = lam + Dl
    err = float(np.max(np.abs(f_new[free] - lam_new * fh))) / max(scale, abs(lam_new), floor)
    return q_new, lam_new, f_new, res, err, Dq


def _correct(system: System, q, lam, f, res, err, c, ix: ImplexSettings, scale, floor):
    """Up to ``ix.corrections`` iterations K(S(q_k)) dq = lambda f_hat - f_int(q_k) with the
    constraint held (c . dq = 0), S the step's positive stiffness at the iterate; returns
    the best iterate, its error and the number of factorizations."""
    asm = system.assembler
    free, fh = asm.free, system.model.load_direction[asm.free]
    best = (q, lam, f, res, err)
    n = 0
    for _ in range(ix.corrections):
        _, S = linear_law(system, system.model.kin.strains(q, system.points),
                          ix.min_stiffness)
        asm.tangent(S)
        n += 1
        da = solve_free(system, lam * fh - f[free])
        db = solve_free(system, fh)
        dl = -float(c @ da) / float(c @ db)
        q = q.copy()
        q[free] += da + dl * db
        lam = lam + dl
        f, res = respond(system, q, "none")
        err = float(np.max(np.abs(f[free] - lam * fh))) / max(scale, abs(lam), floor)
        if not np.isfinite(err):
            break
        if err < best[4]:
            best = (q, lam, f, res, err)
        if err <= ix.target:
            break
    return (*best, n)

