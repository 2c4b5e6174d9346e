"""One load step: Newton-Raphson on equilibrium plus a path-following constraint.

Convergence (both must hold):
- force: ||r||_inf <= tol_force x F, F = max(|lambda| |f_hat|_inf, the largest platen force so
  far, a floor of sigma_t x width x 1e-3): the residual is small against the reactions;
- energy: |dq_k . r_k| <= tol_energy x max(|dq_0 . r_0|, |lambda f_hat . Dq|).
The LDPM law has kinks (stick-slip, crack closure): where a correction raises the residual,
it is halved up to ``line_search`` times (backtracking on ||r||). A step whose iterations still
stall is accepted at its best iterate if that meets ``tol_force_loose``, and the run counts
such steps. With ``stall`` > 0 the iterations end, failed, once that many have passed
without a new least residual while none met ``tol_force_loose`` (a cycling secant iteration
otherwise runs to its cap). The step never touches the committed facet state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .controls import ArcLength, LinearConstraint, StepFailure
from .linear import SolverError
from .static import System, respond, solve_free


@dataclass(frozen=True)
class NewtonSettings:
    """newton: "full" (consistent tangent each iteration), "modified" (the tangent of the
    step's first iteration kept, no refactorization), "secant" (secant facet stiffness)."""

    newton: str = "full"
    max_iterations: int = 30
    tol_force: float = 1e-5
    tol_energy: float = 1e-12
    tol_force_loose: float = 1e-3
    line_search: int = 4
    softening: str = "implicit"      # or "explicit": tensile history held within the step
    stall: int = 0                   # > 0: this many iterations without a new least
                                     # residual, none within tol_force_loose, fail the step


@dataclass
class StepResult:
    converged: bool
    q: np.ndarray
    lam: float
    iterations: int
    residuals: list[float] = field(default_factory=list)
    state: object = None
    f_int: np.ndarray | None = None
    reason: str = ""
    tangent: np.ndarray | None = None   # material tangents of the converged iterate
    loose: bool = False                 # accepted on the loose tolerance


def newton_step(system: System, q0: np.ndarray, lam0: float, f_hat: np.ndarray,
                constraint: LinearConstraint | ArcLength, settings: NewtonSettings,
                force_scale: float, viscosity: float = 0.0) -> StepResult:
    """Solve one step from the converged (q0, lam0); the tangent in system's matrix (the last
    one assembled, at q0) is the predictor's. viscosity: see static.respond."""
    free = system.assembler.free
    fh = f_hat[free]
    kind = "secant" if settings.newton == "secant" else "consistent"
    frozen = settings.softening == "explicit"
    try:
        dq_f = solve_free(system, fh)
        zero = np.zeros(len(free))
        Dl = (constraint.predictor(dq_f) if isinstance(constraint, ArcLength)
              else constraint.correction(zero, 0.0, zero, dq_f))
    except (StepFailure, SolverError) as exc:
        return StepResult(False, q0, lam0, 0, reason=f"predictor: {exc}")
    Dq = Dl * dq_f

    def evaluate(Dq, Dl, with_tangent):
        q = q0.copy()
        q[free] += Dq
        lam = lam0 + Dl
        f, res = respond(system, q, kind if with_tangent else "none", frozen, viscosity)
        r = f[free] - lam * fh
        if with_tangent and hasattr(constraint, "update"):
            constraint.update(q, res)       # a constraint on the facets' state
        return q, lam, f, res, r

    q, lam, f, res, r = evaluate(Dq, Dl, True)
    residuals: list[float] = []
    best, best_it = None, 0
    energy0, last_energy = None, 0.0
    for it in range(1, settings.max_iterations + 1):
        rnorm = float(np.max(np.abs(r)))
        residuals.append(rnorm)
        if not np.isfinite(rnorm):
            return StepResult(False, q0, lam0, it, residuals, reason="residual is not finite")
        scale = max(force_scale, abs(lam) * float(np.max(np.abs(fh))))
        step_work = abs(lam * float(fh @ Dq))
        energy_ok = energy0 is None or last_energy <= settings.tol_energy * max(energy0,
                                                                               step_work)
        if rnorm <= settings.tol_force * scale and (energy_ok or rnorm <= 1e-13 * scale):
            return StepResult(True, q, lam, it, residuals, res.state, f, tangent=res.tangent)
        if best is None or rnorm < best[0]:
            best, best_it = (rnorm, q, lam, res, f, scale), it
        elif (settings.stall and it - best_it >= settings.stall
              and best[0] > settings.tol_force_loose * best[5]):
            break          # no iterate acceptable yet, none better for ``stall``: given up
        try:
            dq_r = solve_free(system, -r)
            if settings.newton != "modified":
                dq_f = solve_free(system, fh)
            dl = constraint.correction(Dq, Dl, dq_r, dq_f)
        except (StepFailure, SolverError) as exc:
            return StepResult(False, q0, lam0, it, residuals, reason=str(exc))
        dq = dq_r + dl * dq_f
        energy = abs(float(dq @ r))
        energy0 = max(energy, 1e-300) if energy0 is None else energy0
        last_energy = energy
        # backtracking on ||r||_2 (the tangent is assembled only for the accepted point)
        r2 = float(r @ r)
        s = 1.0
        for _ in range(settings.line_search):
            trial = evaluate(Dq + s * dq, Dl + s * dl, False)
            if float(trial[4] @ trial[4]) <= r2:
                break
            s *= 0.5
        Dq, Dl = Dq + s * dq, Dl + s * dl
        reassemble = settings.newton != "modified"
        q, lam, f, res, r = evaluate(Dq, Dl, reassemble)
    done = len(residuals)              # the iterations made (fewer where they stalled)
    if best is not None and best[0] <= settings.tol_force_loose * best[5]:
        rnorm, q, lam, res, f, _ = best
        _, res = respond(system, q, kind, frozen, viscosity)   # the matrix: the tangent at q
        return StepResult(True, q, lam, done, residuals, res.state, f,
                          tangent=res.tangent, loose=True)
    stalled = (f", stalled {done - best_it} after its least {best[0]:.2e} at iteration "
               f"{best_it}" if done < settings.max_iterations else "")
    return StepResult(False, q0, lam0, done, residuals,
                      reason=f"no convergence in {done} iterations (residual "
                             f"{residuals[-1]:.2e}{stalled})")


def linearly_implicit_step(system: System, q0: np.ndarray, lam0: float, f_hat: np.ndarray,
                           constraint: LinearConstraint, frozen: bool,
                           viscosity: float) -> StepResult:
    """One Newton iteration of the damped problem from q0, accepted whatever residual it
    leaves: the linearly implicit Euler step of pseudo-transient continuation (Kelley & Keyes
    1998). Where the facet law jumps (a slipped facet opening, eq 20 against 40), the damped
    problem may have no root near q0 and Newton cycles; this step crosses the jump, and the
    next damped step starts from the other side. The caller marks the step as out of balance."""
    free = system.assembler.free
    fh = f_hat[free]
    f, _ = respond(system, q0, "consistent", frozen, viscosity)
    r = f[free] - lam0 * fh
    try:
        dq_r = solve_free(system, -r)
        dq_f = solve_free(system, fh)
        zero = np.zeros(len(free))
        dl = constraint.correction(zero, 0.0, dq_r, dq_f)
    except (StepFailure, SolverError) as exc:
        return StepResult(False, q0, lam0, 1, reason=f"linearly implicit step: {exc}")
    q = q0.copy()
    q[free] += dq_r + dl * dq_f
    f, res = respond(system, q, "none", frozen, viscosity)
    return StepResult(True, q, lam0 + dl, 1, [float(np.max(np.abs(r)))], res.state, f,
                      loose=True)
