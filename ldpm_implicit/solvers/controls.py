"""Path-following constraints for one load step.

The load is a force lambda * f_hat on the top platen (f_hat = the unit platen force, directed
by the loading), so every control below is a constraint g(dq, dl) = 0 added to the equilibrium
r(q, lambda) = f_int(q) - lambda f_hat = 0, solved by the bordered two-solve scheme (one
factorization, solves for -r and f_hat):

- DisplacementControl: the platen displacement increases by tau (g = c.dq - tau, c = the top
  platen's DOF): classical displacement control, which cannot pass a snap-back in it.
- IndirectControl: g = c.dq - tau on a combination c of DOFs (the specimen's lateral expansion,
  a crack-opening gauge) that grows monotonically through the snap-back; "cmod" names it on
  a notched scene, whose gauge is the crack mouth's opening (the laboratory's control).
- ArcLength (Crisfield): |dq|^2 + psi^2 dl^2 |f_hat|^2 = tau^2 (psi = 0: cylindrical), the root
  nearest the previous increment.
- dissipation (Verhoosel, Remmers & Gutierrez 2009, the general form): the energy dissipated
  in the step, computed from the facets (internal work minus the change of stored elastic
  energy), equals tau; "dissipation_secant" is Gutierrez's (2004) form for secant unloading,
  G = 1/2 (lambda_0 f_hat.dq - dl f_hat.q_0), which misses the energy of cracks that unload
  with the elastic slope (as LDPM's do).
Each returns the load-factor correction for the iterative correction dq_r (from -r) and dq_f
(from f_hat): dq = dq_r + d_lambda dq_f.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .static import solve_free

# the path-following controls (the Newton scheme serves all, IMPL-EX the linear ones);
# "cmod" is the indirect control of a notched scene, its gauge the crack mouth's opening
CONTROLS = ("displacement", "arc_length", "indirect", "dissipation", "dissipation_secant",
            "cmod")
LINEAR_CONTROLS = ("displacement", "indirect", "cmod")


class StepFailure(Exception):
    """The step cannot be completed at this length (e.g. no real arc-length root)."""


@dataclass
class LinearConstraint:
    """g = h_q . Dq + h_l Dl - tau (Dq, Dl: increments since the last converged step)."""

    h_q: np.ndarray
    h_l: float
    tau: float
    name: str

    def value(self, Dq: np.ndarray, Dl: float) -> float:
        return float(self.h_q @ Dq + self.h_l * Dl - self.tau)

    def step_load(self, dq_r, dq_f) -> float:
        """The load increment of a whole step from the last converged state (Dq = 0,
        Dl = 0) in one bordered solve: dq_r from the out-of-balance, dq_f from f_hat."""
        denom = float(self.h_q @ dq_f) + self.h_l
        if abs(denom) < 1e-300:
            raise StepFailure(f"{self.name}: the constraint is blind to the load")
        return (self.tau - float(self.h_q @ dq_r)) / denom

    def correction(self, Dq, Dl, dq_r, dq_f) -> float:
        denom = self.h_q @ dq_f + self.h_l
        if abs(denom) < 1e-300:
            raise StepFailure(f"{self.name}: the constraint is blind to the load")
        return float(-(self.value(Dq, Dl) + self.h_q @ dq_r) / denom)


def displacement_control(c: np.ndarray, tau: float) -> LinearConstraint:
    return LinearConstraint(c, 0.0, tau, "displacement")


def indirect_control(c: np.ndarray, tau: float) -> LinearConstraint:
    return LinearConstraint(c, 0.0, tau, "indirect")


def dissipation_control(f_hat: np.ndarray, q0: np.ndarray, lam0: float,
                        tau: float) -> LinearConstraint:
    """G = 1/2 (lambda_0 f_hat.Dq - Dl f_hat.q_0) = tau (eq of Gutierrez 2004)."""
    return LinearConstraint(0.5 * lam0 * f_hat, -0.5 * float(f_hat @ q0), tau, "dissipation")


class ExactDissipation:
    """g = D(q) - tau, D the energy dissipated in the step by the facets (N mm per mm):
    D = sum_p w_p [1/2 (s_n + s) . (e - e_n)] - (E_el(s) - E_el(s_n)), E_el = sum w s C^-1 s / 2,
    C = diag(E_N, alpha E_0). Its gradient is assembled like an internal force with the
    partials dD/de_j = w [1/2 (s_n + s)_j + sum_k D_kj (1/2 (e - e_n)_k - s_k / C_k)]."""

    name = "dissipation"

    def __init__(self, system, tau: float, response_n):
        self.system, self.tau = system, tau
        self.update(None, response_n, at_start=True)

    def update(self, q, res, at_start: bool = False) -> None:
        sys_ = self.system
        p = sys_.model.params
        old = sys_.state
        new = old if at_start else res.state
        E_N = np.where(old.yielded & (new.eps_N <= 0), p.Ed_ratio * p.E0, p.E0)
        E_T = p.alpha * p.E0
        sN, sT = (old.sigma_N, old.sigma_T) if at_start else (res.sigma_N, res.sigma_T)
        dN, dT = new.eps_N - old.eps_N, new.eps_T - old.eps_T
        w = sys_.model.kin.weight[sys_.points]
        value = np.sum(w * (0.5 * (old.sigma_N + sN) * dN + 0.5 * (old.sigma_T + sT) * dT
                            - (sN**2 - old.sigma_N**2) / (2 * E_N)
                            - (sT**2 - old.sigma_T**2) / (2 * E_T)))
        asm = sys_.assembler
        self.value_now = asm.sum_over_ranks(value)
        D = res.tangent
        if D is None:               # modified Newton: keep the last gradient
            return
        aN, aT = 0.5 * dN - sN / E_N, 0.5 * dT - sT / E_T
        g = [D[:, 0, j] * aN + D[:, 1, j] * aT for j in range(3)]
        g[0] = g[0] + 0.5 * (old.sigma_N + sN)
        g[1] = g[1] + 0.5 * (old.sigma_T + sT)
        self.h_q = asm.internal_force(g[0], g[1], g[2])[asm.free]

    def value(self, Dq, Dl) -> float:
        return self.value_now - self.tau

    def correction(self, Dq, Dl, dq_r, dq_f) -> float:
        denom = float(self.h_q @ dq_f)
        if abs(denom) < 1e-300:
            raise StepFailure("dissipation: the constraint is blind to the load")
        return float(-(self.value(Dq, Dl) + self.h_q @ dq_r) / denom)


@dataclass
class ArcLength:
    """Crisfield's arc length: |Dq|^2 + psi^2 Dl^2 |f_hat|^2 = tau^2; psi = 0 is cylindrical."""

    tau: float
    psi: float
    f_norm2: float
    previous: np.ndarray | None     # the last converged increment, for the root choice
    name: str = "arc_length"

    def predictor_sign(self, dq_f: np.ndarray) -> float:
        if self.previous is None or not np.any(self.previous):
            return 1.0
        return 1.0 if float(self.previous @ dq_f) >= 0 else -1.0

    def predictor(self, dq_f: np.ndarray) -> float:
        scale = np.sqrt(dq_f @ dq_f + self.psi**2 * self.f_norm2)
        return self.predictor_sign(dq_f) * self.tau / scale

    def correction(self, Dq, Dl, dq_r, dq_f) -> float:
        w = Dq + dq_r
        s = self.psi**2 * self.f_norm2
        a = dq_f @ dq_f + s
        b = 2.0 * (dq_f @ w) + 2.0 * s * Dl
        c = w @ w + s * Dl**2 - self.tau**2
        disc = b * b - 4 * a * c
        if disc < 0:
            raise StepFailure("arc length: no real root (complex roots)")
        roots = ((-b + np.sqrt(disc)) / (2 * a), (-b - np.sqrt(disc)) / (2 * a))
        # the root whose new increment is closest in direction to the current one
        ref = Dq if np.any(Dq) else (self.previous if self.previous is not None else dq_f)
        cos = [float((w + r * dq_f) @ ref) for r in roots]
        return float(roots[int(np.argmax(cos))])


def constraint_for(control: str, tau: float, f_hat, gauge, q, lam: float, psi: float, prev,
                   free, blind_ratio: float, system, predictor_D=None):
    """The constraint of ``control`` for a step of length ``tau`` from (q, lam); a dissipation
    control that cannot see the dissipation yet (blind) is a StepFailure."""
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
