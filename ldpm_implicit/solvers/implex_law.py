"""The IMPL-EX step's linear law and solves (docs/solvers.md, "Step schemes"): each point's
stress linear in its strains within a step, its branch and slope taken at the extrapolated
strains; the step's bordered linear problem; the secant corrections on the full law."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..mechanics.model import TANGENT_FLOOR, evaluate, force_weights
from .controls import StepFailure, indirect_control
from .implex_settings import Settings
from .linear import SolverError
from .static import System, respond, solve_free


@dataclass
class Trial:
    """A solved step (or an iterate of one): the displacements ``q``, load ``lam``, internal
    force ``f_int``, the full law's ``res``ponse there and its out-of-balance ``err`` (x the
    scale); ``Dq``: the step's increment of the free DOFs and ``zero``: (Dq0, Dl0), the same
    solve at a zero length (linear_step's; None after corrections); ``factorizations`` it
    took; ``passage``: the dynamic passage it ended with (implex_passage), if any."""

    q: np.ndarray
    lam: float
    f_int: np.ndarray
    res: object
    err: float
    Dq: np.ndarray | None = None
    zero: tuple | None = None
    factorizations: int = 1
    passage: object = None


def bordered_load(c: np.ndarray, tau: float, a: np.ndarray, b: np.ndarray) -> float:
    """The load increment that meets the linear control c . Dq = tau for Dq = a + Dl b (the
    controls' bordered solve, controls.LinearConstraint.step_load)."""
    try:
        return indirect_control(c, tau).step_load(a, b)
    except StepFailure:
        raise SolverError("implex: the control is blind to the load") from None


def linear_law(system: System, eps_star, min_stiffness: float = 0.0, chord=None,
               response=None):
    """The step's linear law s~(e) = s0 + S (e - e_n) at this rank's points, its branch and
    slope taken at the extrapolated strains e* = eps_star (e_N, e_T, e_V at this rank's
    points): (s0 (p, 2), S (p, 2, 3)). response: the law already evaluated there from the
    committed state with its "compression" tangent (``law_at``), else it is evaluated here.

    In compression S is the law's consistent tangent at e* (elastic, pore collapse, sliding
    friction). In tension, where e* lies on the tensile boundary, s~ is the secant
    k* (e_N, alpha (e_T - slip)) with k* = sigma / eps at e*: IMPL-EX's extrapolated
    damage, which keeps S positive through softening; inside it, the elastic stiffness.
    chord: (mask, k_N, k_T) from ``chords``, the points that answer with their chord."""
    model, pts = system.model, system.points
    p = model.params
    a = p.alpha
    # (the law's tangent at the points in tension is not read: they get their own below)
    res = (response if response is not None
           else evaluate(model, eps_star, system.state, pts, "compression"))
    S = res.tangent.copy()
    st = res.state
    # the points in tension (the law's branch at e*), their secants in a compiled loop
    # (law_kernel.tension_secants: the boundary as the law has it at e*, omega of the
    # strain (18), eps_max of the maxima (28), the k_t rule; inside the boundary with a
    # stress the elastic stiffness of the effective-stress predictor, as the consistent
    # tangent of (19)-(20) turns indefinite as omega changes; at zero stress, an open gap,
    # the secant to the boundary, the stiffness it reloads to). The linear law from the
    # committed state: s~(e_n) = s_n, except on the softening boundary, where it is the
    # secant k (e_N, alpha (e_T - slip)) through the origin
    from ..mechanics.law_kernel import law_constants, tension_secants

    it = np.flatnonzero(~model.platen_point[pts] & (st.eps_N > 0))
    old = system.state
    s0 = np.stack([old.sigma_N, old.sigma_T], axis=-1)
    tension_secants(law_constants(p, TANGENT_FLOOR), np.asarray(pts), it,
                    model.const.sigma_t, model.const.H_t, st.eps_N, st.eps_T, st.sigma_N,
                    st.sigma_T, st.eps_N_max, st.eps_T_max, st.eps_T_slip, old.eps_N,
                    old.eps_T, S, s0)
    if chord is not None:
        # a point whose last two increments alternate answers with the chord of its last
        # increment from its committed stress: a point switching branch every step (open
        # and shut, stick and slip) sets up a two-step cycle the step control cannot leave
        # (a paper squares specimen past the peak: 4753 steps at the shortest step, each
        # 1.00-1.03 % out of balance, two cells' residuals alternating in sign; with the
        # chord 0.14 % at the next step, 0.02 % after 5). Off by default: at the final
        # drop the chords' soft points sent 9 of 29 study specimens through runs of
        # dynamic passages booking -2 to -12 % jump work (docs/solvers.md)
        alt, kN, kT = chord
        S[alt] = 0.0
        S[alt, 0, 0] = kN[alt]
        S[alt, 1, 1] = kT[alt]
        s0[alt, 0] = old.sigma_N[alt]
        s0[alt, 1] = old.sigma_T[alt]
    if min_stiffness > 0:
        # a fragment held only by wide-open or sliding facets has ~no stiffness and moves
        # far under a small residual: steps a little longer than the shortest came out
        # 20-2000 % out of balance, and plateaus took thousands of shortest steps
        # (measured on 4 paper specimens to 20 % post-peak: 32 840 steps without a floor,
        # one run at the 20 000-step cap; 6371 with 1e-4 E0, 5207 with 3e-4, 4233 with
        # 1e-3). The matrix only: the law, and so every check, is untouched. 1e-3 E0 sent
        # a 40 x 80 mm specimen onto its brittle branch at one target and not at the
        # halved one (tests/test_schemes.py); 3e-4 E0 did not
        # (in place, compiled: numpy's masked gathers and scatters took 0.1 ms, its
        # np.maximum(..., where=) on the diagonals' views 15 us)
        from ..mechanics.kernels import floor_diagonals

        floor_diagonals(S, ~model.platen_point[pts], min_stiffness * p.E0,
                        min_stiffness * a * p.E0)
    return s0, S


def extrapolated(eps_n, de_last, de_prev, r: float, growth: float = 0.0):
    """e* = e_n + r De_n at the points whose last two increments (e_N, e_T) point the same
    way; e_n where they alternate (a point zig-zagging between two steps is no guide to the
    next one: extrapolating it feeds the oscillation).

    growth > 0: a strain component whose last increment is larger in size than the one
    before also gets the growth between them, r (1 + r) / 2 (De_n - De_n-1), at most
    ``growth`` x r |De_n| (the second-order term in the step count, steps taken as equally
    long: after a step that grew, a steady point counts as growing too). A crack that opens
    faster from step to step is where the first-order prediction lags (measured on the 30
    paper specimens: docs/solvers.md, "A lead where increments grow")."""
    from ..mechanics.kernels import extrapolate_into

    if r == 0.0:
        return eps_n
    steady = np.sum(de_last[:2] * de_prev[:2], axis=0) >= 0.0
    out = []
    for e, d, dp in zip(eps_n, de_last, de_prev):
        # (compiled: r d, its growth r (1 + r) / 2 (d - dp) capped at growth x |r d| where
        # |d| > |dp|, added to e at the steady points; numpy's operations in its order)
        out.append(np.empty(len(e)))
        extrapolate_into(np.ascontiguousarray(e, dtype=float),
                         np.ascontiguousarray(d, dtype=float),
                         np.ascontiguousarray(dp, dtype=float), steady, float(r),
                         float(growth), out[-1])
    return tuple(out)


def chords(system: System, de_last, de_prev, ds_last, min_stiffness: float = 0.0):
    """The points whose last two increments (e_N, e_T) alternate, and the chord of each
    point's last increment, k_N = Ds_N / De_N in [floor, E0], k_T = Ds_T / De_T in
    [floor, alpha E0] (floor: min_stiffness x the elastic one, at least the tangent floor;
    the elastic one where the increment is ~0): (mask, k_N, k_T) for ``linear_law``."""
    model = system.model
    p = model.params
    lo = max(min_stiffness, TANGENT_FLOOR)
    alt = (np.sum(de_last[:2] * de_prev[:2], axis=0) < 0.0) & ~model.platen_point[system.points]
    with np.errstate(divide="ignore", invalid="ignore"):
        kN = np.where(np.abs(de_last[0]) > 1e-12, ds_last[0] / de_last[0], p.E0)
        kT = np.where(np.abs(de_last[1]) > 1e-12, ds_last[1] / de_last[1], p.alpha * p.E0)
    return (alt, np.clip(kN, lo * p.E0, p.E0),
            np.clip(kT, lo * p.alpha * p.E0, p.alpha * p.E0))


def out_of_balance(residual: np.ndarray, lam: float, scale: float, floor: float,
                   weight: np.ndarray | None = None) -> float:
    """||residual||_inf (the free DOFs' f_int - lambda f_hat: N/mm, and N mm/mm for the
    rotations) over the largest platen force so far (``scale``), the current one, or
    ``floor``: a step's error. weight: the free DOFs' factors of ``balance_weights`` (None:
    the residual as it is)."""
    if weight is not None:
        residual = residual * weight
    return float(np.max(np.abs(residual), initial=0.0)) / max(scale, abs(lam), floor)


def balance_weights(system: System, measure: str) -> np.ndarray | None:
    """The (n_dofs,) factors of the out-of-balance measure (``implex_settings.Settings.balance``):
    None for "dofs" (each DOF's residual as it is: a cell's moment in N mm/mm against forces
    in N/mm, so it counts rho = 2-5 mm times the force at its radius of gyration that makes
    it); model.force_weights for "forces" (moments over rho; docs/solvers.md, "The
    out-of-balance of the rotations")."""
    if measure == "dofs":
        return None
    if measure == "forces":
        return force_weights(system.model)
    raise ValueError(f"balance = {measure!r}: expected 'dofs' or 'forces'")


def linear_step(system: System, q, lam, eps_star, tau, c, scale, floor, carry=None,
                 min_stiffness: float = 0.0, chord=None, weight=None):
    """Solve the step's linear problem linearised at eps_star, K Dq = (lam + Dl) f_hat -
    f~(q_n), c . Dq = tau (one factorization, two solves), and evaluate the full law there:
    a Trial (its zero: the solution of the same solve at tau = 0, a zero-length step).
    chord: as linear_law's; weight: the free DOFs' of ``balance_weights``."""
    asm = system.assembler
    free = asm.free
    fh = system.model.load_direction[free]
    s0, S = linear_law(system, eps_star, min_stiffness, chord)
    asm.tangent(S)
    f0 = asm.internal_force(s0[:, 0], s0[:, 1])
    if system.model.region is not None:       # (linear: its force at q_n)
        f0 = f0 + system.model.region.force(q)
    rhs = lam * fh - f0[free]
    if carry is not None:
        rhs = rhs + carry
    a0 = solve_free(system, rhs)
    b = solve_free(system, fh)
    Dl = bordered_load(c, tau, a0, b)
    Dq = a0 + Dl * b
    q_new = q.copy()
    q_new[free] += Dq
    f_new, res = law_at(system, q_new)      # (its tangent: for the corrections, if any)
    lam_new = lam + Dl
    err = out_of_balance(f_new[free] - lam_new * fh, lam_new, scale, floor, weight)
    l0 = bordered_load(c, 0.0, a0, b)
    return Trial(q_new, lam_new, f_new, res, err, Dq, (a0 + l0 * b, l0))


def law_at(system: System, q):
    """respond(system, q) with the tangent linear_law reads, kept in the response, not
    assembled: (f_int, response)."""
    return respond(system, q, "compression", assemble=False)


def anderson_mix(xs: Sequence[np.ndarray], fs: Sequence[np.ndarray],
                 rs: Sequence[np.ndarray]) -> np.ndarray:
    """Anderson's mixing (type II, Walker & Ni 2011) of modified iterations x -> x + f(x):
    the correction to the newest increment fs[-1] that the last len(xs) - 1 differences of
    the iterates ``xs``, their increments ``fs`` and residuals ``rs`` give, gamma minimising
    |rs[-1] - dR gamma|_2: x_new = xs[-1] + fs[-1] - (dX + dF) gamma (returned: the
    (dX + dF) gamma to subtract; zeros with one iterate). Every iterate meets the step's
    constraint and every increment keeps it, so the mixed one does too."""
    if len(xs) < 2:
        return np.zeros_like(fs[-1])
    dR = np.diff(np.array(rs), axis=0).T
    gamma = np.linalg.lstsq(dR, rs[-1], rcond=None)[0]
    return (np.diff(np.array(xs), axis=0) + np.diff(np.array(fs), axis=0)).T @ gamma


def correct(system: System, trial: Trial, c, ix: Settings, scale, floor, chord=None,
            weight=None) -> Trial:
    """Up to ``ix.corrections`` iterations K dq = lambda f_hat - f_int(q_k) with the
    constraint held (c . dq = 0) from ``trial``: K the step's positive stiffness at the
    iterate (chord: as linear_law's; weight: as linear_step's), a factorization each, or
    the last factorization kept (``corrections_matrix`` "step"; "anderson": its increments
    mixed over the last ``anderson_depth`` iterates, ``anderson_mix``, the residuals
    weighed as the out-of-balance is); returns the best iterate, with the number of
    factorizations the iterations took."""
    asm = system.assembler
    free, fh = asm.free, system.model.load_direction[asm.free]
    q, lam, f, res, err = trial.q, trial.lam, trial.f_int, trial.res, trial.err
    best = (q, lam, f, res, err)
    n = 0
    keep = ix.corrections_matrix != "iterate"
    depth = ix.anderson_depth if ix.corrections_matrix == "anderson" else 0
    # the law at the iterate with the tangent linear_law reads (``law_at``: linear_step's
    # response has it); the step's matrix kept needs none
    law = None
    if not keep:
        law = res if res.tangent is not None else law_at(system, q)[1]
    db = None
    # Anderson's history, the last depth + 1: the iterates (q, lambda), increments, residuals
    xs, fs, rs = (deque(maxlen=depth + 1) for _ in range(3))
    for _ in range(ix.corrections):
        if not keep:
            _, S = linear_law(system, None, ix.min_stiffness, chord, response=law)
            asm.tangent(S)
            n += 1
        if not keep or db is None:       # (with the matrix kept: the same each time)
            db = solve_free(system, fh)
        r = f[free] - lam * fh
        da = solve_free(system, -r)
        dl = bordered_load(c, 0.0, da, db)
        dq = da + dl * db
        if depth:
            xs.append(np.append(q[free], lam))
            fs.append(np.append(dq, dl))
            rs.append(r if weight is None else r * weight)
            mix = anderson_mix(xs, fs, rs)
            dq, dl = dq - mix[:-1], dl - mix[-1]
        q = q.copy()
        q[free] += dq
        lam = lam + dl
        # evaluated once for both this iterate's check and the next iteration's matrix (the
        # law's cost is most of an iteration's)
        f, res = respond(system, q, "none") if keep else law_at(system, q)
        law = res
        err = out_of_balance(f[free] - lam * fh, lam, scale, floor, weight)
        if not np.isfinite(err):
            break
        if err < best[4]:
            best = (q, lam, f, res, err)
        if err <= ix.target:
            break
    return Trial(*best, factorizations=n)


def own_error(system: System, q, lam, zero, r_n, f_new, lam_new, scale, floor,
              weight=None) -> float:
    """A step's own error past the peak: its out-of-balance less what a step of zero length
    (the same solve at tau = 0, ``zero`` = (Dq0, Dl0) from ``linear_step``: one more law
    evaluation, no factorization) leaves where it leaves the last out-of-balance ``r_n`` as
    it was (within 20 %). There the step's matrix cannot move it (a cell its open or sliding
    facets do not hold, pushed by a force they do not answer), and what the zero-length step
    leaves is not the step's length's (measured on a paper ellipses_3 specimen's plateau:
    0.23 % at 0.05 to 16 x the step, over the target, which held the step there for 6469
    steps)."""
    free = system.assembler.free
    fh = system.model.load_direction[free]
    dq0, dl0 = zero
    q0 = q.copy()
    q0[free] += dq0
    r0 = respond(system, q0, "none")[0][free] - (lam + dl0) * fh
    r_new = f_new[free] - lam_new * fh
    unmoved = np.abs(r0 - r_n) <= 0.2 * np.abs(r_n)
    return out_of_balance(np.where(unmoved, r_new - r0, r_new), lam_new, scale, floor,
                          weight)


def openings_losing_shear(old, new, shear: float) -> np.ndarray:
    """The points that went from compression to tension between the facet states ``old`` and
    ``new`` with a shear over ``shear`` (MPa) before and under 0.2 x it after: cracked facets
    that leave friction's cohesion for their damaged tensile boundary (docs/theory.md)."""
    return ((old.eps_N <= 0) & (new.eps_N > 0) & (np.abs(old.sigma_T) > shear)
            & (np.abs(new.sigma_T) < 0.2 * np.abs(old.sigma_T)))


def opened_losing_shear(old, new, shear: float) -> bool:
    """Whether any point did (``openings_losing_shear``)."""
    return bool(np.any(openings_losing_shear(old, new, shear)))
