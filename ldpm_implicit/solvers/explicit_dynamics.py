"""Explicit dynamics (central difference, lumped masses): the baseline the implicit schemes
are timed against, and the reference curve up to the peak.

Each cell is a rigid body of mass m = rho A and polar moment J = m A / (2 pi) (the disc of the
cell's area: a cell's own second moment differs by its shape factor, which moves the
rotational frequencies, not the quasi-static answer). The top platen is driven at the
velocity v(t) = v0 (1 - cos(pi t / t_r)) / 2 for t < t_r, then v0; v0 reaches an axial strain
of 1e-3 in ``periods_per_permil`` axial periods T = 2 H / c, c = sqrt(E / rho) of the elastic
lattice, t_r = 2 T. Mass-proportional damping C = 2 zeta omega_1 M (omega_1 = 2 pi / T).

Central difference: v(n+1/2) = v(n-1/2) + dt M^-1 (-f_int(q_n) - C v), q(n+1) = q_n + dt
v(n+1/2), with the facet law evaluated and committed every step (compiled:
mechanics/law_kernel.py). dt = ``safety`` x 2 / w_max, w_max^2 the largest eigenvalue of
M^-1 K with the elastic K (Lanczos). The step's own equation holds exactly
(``out_of_balance`` = 0); how far from quasi-static the run is shows in ``kinetic_energy``.
Energies: external = stored + dissipated + kinetic + damping work.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..settings import Checked, setting
from .energy import Committed, Energy, account, stored_energy
from .path import PathResult, PathSettings, Peak, StepRecord, target_reached
from .problem import CONCRETE_DENSITY, PathProblem
from .static import System, respond
from .stepping import PeakMixin

NAME = "explicit_dynamics"
# the loop's state between two steps: what a checkpoint keeps, a resumed run restores
DYNAMICS_LOOP = ("q", "v", "f_old", "t", "n", "track", "energy", "damping_work", "records",
                 "state")
SAFETY = 0.8             # dt = SAFETY x 2 / omega_max (Settings.safety's default, relax's)
NOISE_FLOOR = 0.1        # x sigma_t x width: a load below it is dynamic noise, not a peak


@dataclass(frozen=True)
class Settings(Checked):
    """Explicit dynamics' ``[solver.explicit_dynamics]``: the loading rate and damping."""

    SECTION: ClassVar[str] = "solver.explicit_dynamics"

    damping: float = setting(0.01, lo=0.0, hi=1.0,
                             doc="zeta at the first axial mode (mass proportional)")
    periods_per_permil: float = setting(15.0, lo=1.0, hi=1e4,
                                        doc="axial periods per 1e-3 of axial strain")
    safety: float = setting(SAFETY, lo=0.0, hi=1.0, lo_open=True,
                            doc="dt = safety x 2 / omega_max")
    record_every: int = setting(20, lo=1, hi=10**6, doc="explicit steps between curve rows")


def axial_period(params, height: float, density: float) -> float:
    """T = 2 H / c (s), c = sqrt(E / rho) with the ideal network's affine modulus
    E = 2 E0 (1 + alpha) / (3 + alpha) (docs/theory.md), an upper bound of the lattice's
    (measuring it costs a solve): T is at most the real one, so a loading is if anything
    faster than periods_per_permil says."""
    E = params.E0 * 2 * (1 + params.alpha) / (3 + params.alpha)
    return 2 * height / np.sqrt(E / density)


def omega_max(system: System, mass: np.ndarray, dyn: np.ndarray) -> float:
    """omega_max (rad/s) of M^-1 K over the dynamic DOFs ``dyn`` (elastic K, one rank): the
    largest eigenvalue of M^-1/2 K M^-1/2 by Lanczos (ARPACK, from a fixed start vector so
    that a run's step does not depend on what ran before it in the process). Softening and
    crushing only lower the stiffness, so the elastic omega_max bounds the run's. On the
    paper specimen (seed 1) it is 0.64 x the Gershgorin bound (``omega_gershgorin``): steps
    1.57 x longer, for 6 ms of Lanczos."""
    from scipy.sparse import csr_matrix, diags
    from scipy.sparse.linalg import eigsh

    asm = system.assembler
    respond(system, np.zeros(system.model.n_dofs))       # the elastic tangent
    indptr, indices, vals = asm.A.getValuesCSR()
    K = csr_matrix((vals, indices, indptr), shape=(asm.n_free,) * 2)
    at = asm.free_index[dyn]
    s = diags(1.0 / np.sqrt(mass[dyn]))
    A = s @ K[at][:, at] @ s
    lam = eigsh(A, k=1, which="LA", tol=1e-8, v0=np.ones(len(dyn)),
                return_eigenvectors=False)[0]
    return float(np.sqrt(lam))


def omega_gershgorin(system: System, mass: np.ndarray, dyn: np.ndarray) -> float:
    """Gershgorin bound of omega_max over the dynamic DOFs (elastic K, serial): the
    relaxation passages' step (``relax``), a bound that needs no eigen-solve."""
    asm = system.assembler
    respond(system, np.zeros(system.model.n_dofs))       # the elastic tangent
    indptr, _, vals = asm.A.getValuesCSR()
    rowsum = np.add.reduceat(np.abs(vals), indptr[:-1]) if len(vals) else np.zeros(1)
    rowsum[np.diff(indptr) == 0] = 0.0
    full = np.zeros(system.model.n_dofs)
    full[asm.free] = rowsum
    return float(np.sqrt(np.max(full[dyn] / mass[dyn])))


class ExplicitScheme(PeakMixin):
    """Central-difference steps behind the step interface of stepping.py: an attempt is one
    explicit step, accepted (a curve row) every ``record_every`` steps and at a target."""

    LOOP = DYNAMICS_LOOP

    def __init__(self, problem: PathProblem, path: PathSettings,
                 settings: Settings | None = None):
        system, masses = problem.system, problem.masses
        if system.assembler.size > 1:
            raise ValueError("scheme = 'explicit_dynamics' runs on one rank")
        if masses is None:
            raise ValueError("explicit dynamics needs the cell masses")
        self.system, self.path = system, path
        self.height, self.width = height, width = problem.height, problem.width
        self.ds = ds = settings or Settings()
        model, asm = system.model, system.assembler
        self.f_hat = f_hat = model.load_direction
        self.driven = int(np.flatnonzero(f_hat)[0])          # the top platen's loaded DOF
        self.dyn = dyn = asm.free[asm.free != self.driven]
        self.report = problem.reported
        self.masses = masses
        self.dt = ds.safety * 2.0 / omega_max(system, masses, dyn)
        period = axial_period(model.params, height, problem.density)
        self.v0 = 1e-3 * height / (ds.periods_per_permil * period)
        self.t_ramp = 2 * period
        self.c_damp = 2 * ds.damping * (2 * np.pi / period)
        self.q = np.zeros(model.n_dofs)
        self.v = np.zeros(model.n_dofs)
        self.minv = np.zeros(model.n_dofs)
        self.minv[dyn] = 1.0 / masses[dyn]
        self.f_old, _ = respond(system, self.q, "none")
        self.energy = Energy(len(system.points))
        self.damping_work = 0.0
        self.records = []
        self.t, self.n = 0.0, 0
        self.track = Peak(floor=NOISE_FLOOR * model.params.sigma_t * width)
        # max_steps counts curve rows, as for the other schemes (a row every record_every
        # explicit steps): a run cut at row n is the same run as a longer one up to it
        self.max_steps = path.max_steps

    @property
    def step(self) -> int:
        """The curve rows so far (what max_steps counts; self.n counts explicit steps)."""
        return len(self.records)

    def attempt(self):
        """One explicit step, committed; returns its platen force where a curve row is due
        (every ``record_every`` steps, and where a target is reached), else None."""
        system, dt, f_hat, driven, dyn = self.system, self.dt, self.f_hat, self.driven, self.dyn
        masses, v = self.masses, self.v
        t_mid = self.t + 0.5 * dt
        vel = self.v0 * (0.5 * (1 - np.cos(np.pi * min(t_mid, self.t_ramp) / self.t_ramp))
                         if t_mid < self.t_ramp else 1.0)
        a = self.minv * (-self.f_old) - self.c_damp * v * (self.minv > 0)
        v_new = v + dt * a
        v_new[driven] = vel * f_hat[driven]
        self.damping_work += dt * self.c_damp * float(
            np.sum(masses[dyn] * (0.5 * (v + v_new))[dyn] ** 2))
        q_new = self.q + dt * v_new
        f_new, res = respond(system, q_new, "none")
        lam_old, lam_new = (self.f_old[driven] * f_hat[driven],
                            f_new[driven] * f_hat[driven])
        account(self.energy, system, Committed(q_new, lam_new, f_new, res.state), self.q,
                lam_old, self.f_old, f_hat)
        system.state = res.state
        self.q, self.v, self.f_old, self.t, self.n = q_new, v_new, f_new, self.t + dt, self.n + 1
        self.track.update(lam_new)       # every explicit step (the loop's: every row)
        d = float(f_hat @ self.q)
        lateral = abs(float(self.report @ self.q)) / self.width if self.report is not None \
            else 0.0
        done = target_reached(self.path, lam_new, self.peak, self.passed_peak, d,
                                    self.height, lateral)
        return lam_new if self.n % self.ds.record_every == 0 or done else None

    def commit(self, lam: float) -> StepRecord:
        system, dyn, report = self.system, self.dyn, self.report
        kinetic = 0.5 * float(np.sum(self.masses[dyn] * self.v[dyn] ** 2))
        return StepRecord(
            step=len(self.records) + 1, force=lam, displacement=float(self.f_hat @ self.q),
            gauge=float(report @ self.q) if report is not None else 0.0,
            external_work=self.energy.external, internal_work=self.energy.internal,
            elastic_energy=stored_energy(system, self.q),
            dissipated_tension=self.energy.tension.sum(),
            dissipated_compression=self.energy.compression.sum(),
            iterations=self.ds.record_every, control="explicit_dynamics", step_length=self.dt,
            jump=False, viscous=self.damping_work, out_of_balance=0.0, kinetic=kinetic)

    def next_length(self, rec) -> None:
        return None                       # a fixed time step

    def result(self, stop: str, complete: bool, wall: float) -> PathResult:
        return PathResult(self.records, stop, [], self.n, 0, wall, self.q, complete=complete,
                          evaluations=self.n, time_step=self.dt)


@dataclass
class Passage:
    """The end of a dynamic passage (``relax``): the state reached, its platen force, the
    explicit steps it took, its out-of-balance / scale and the work the damping took."""

    q: np.ndarray
    lam: float
    f_int: np.ndarray
    state: object
    steps: int
    error: float
    damping_work: float


def relax(system: System, q: np.ndarray, f_int: np.ndarray, masses: np.ndarray,
          energy: Energy, scale: float, tolerance: float, height: float,
          damping: float = 0.5, max_periods: float = 40.0, density: float = CONCRETE_DENSITY,
          weight: np.ndarray | None = None) -> Passage:
    """A dynamic passage at a fixed platen: from (q, its committed state), damped explicit
    dynamics of the cells (lumped ``masses``, mass damping ``damping`` x critical at the first
    axial mode) until ||f_int||_inf over the cells' DOFs (times ``weight``, the (n_dofs,)
    factors of implex_law.balance_weights, if given) <= tolerance x scale, or for at most
    ``max_periods`` axial periods. Each explicit step is committed and its work added to
    ``energy`` (the platen does none); the kinetic energy left at the end is taken by the
    damping too (the quasi-static path resumes at rest). Where a step of a quasi-static
    scheme finds no equilibrium near it (a fragment released), the structure moves to the
    next one as a test machine would let it."""
    model, asm = system.model, system.assembler
    f_hat = model.load_direction
    driven = int(np.flatnonzero(f_hat)[0])
    dyn = asm.free[asm.free != driven]
    dt = SAFETY * 2.0 / omega_gershgorin(system, masses, dyn)
    period = axial_period(model.params, height, density)
    c_damp = 2 * damping * (2 * np.pi / period)
    minv = np.zeros(model.n_dofs)
    minv[dyn] = 1.0 / masses[dyn]
    v = np.zeros(model.n_dofs)
    lam = float(f_int[driven] * f_hat[driven])
    work = 0.0
    n, n_max = 0, int(max_periods * period / dt)
    wd = 1.0 if weight is None else weight[dyn]
    err = float(np.max(np.abs(f_int[dyn] * wd))) / scale
    while err > tolerance and n < n_max:
        v_new = v + dt * (minv * (-f_int) - c_damp * v * (minv > 0))
        v_new[driven] = 0.0
        work += dt * c_damp * float(np.sum(masses[dyn] * (0.5 * (v + v_new))[dyn] ** 2))
        q_new = q + dt * v_new
        f_new, res = respond(system, q_new, "none")
        lam_new = float(f_new[driven] * f_hat[driven])
        account(energy, system, Committed(q_new, lam_new, f_new, res.state), q, lam, f_int,
                f_hat)
        system.state = res.state
        q, v, f_int, lam, n = q_new, v_new, f_new, lam_new, n + 1
        err = float(np.max(np.abs(f_int[dyn] * wd))) / scale
    work += 0.5 * float(np.sum(masses[dyn] * v[dyn] ** 2))
    return Passage(q, lam, f_int, system.state, n, err, work)


Scheme = ExplicitScheme
