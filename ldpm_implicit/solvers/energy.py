"""Energy per converged step (N mm per mm thickness): external work
sum 1/2 (P_n + P_n+1) d_delta, internal work sum_p w_p 1/2 (s_n + s_n+1) . d_eps, stored
elastic energy sum_p w_p (s_N^2 / E_N + s_T^2 / (alpha E_0)) / 2, and the dissipation
(internal work minus stored energy), split into points in tension (fracture) and in
compression (friction, pore collapse); during relaxation the work the facets did not take
went into the damping (viscous).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .static import System


@dataclass
class Committed:
    """What ``account`` reads of an accepted step: displacements, load, internal force and
    the facet state."""

    q: np.ndarray
    lam: float
    f_int: np.ndarray
    state: object


@dataclass
class Energy:
    """Running energy sums; per-point arrays are this rank's points."""

    n: int
    external: float = 0.0
    internal: float = 0.0
    viscous: float = 0.0      # work of the relaxation's damping (all ranks)

    def __post_init__(self):
        self.tension = np.zeros(self.n)
        self.compression = np.zeros(self.n)


def snapshot_energy(energy: Energy) -> Energy:
    """A copy of the running sums (to redo a step's accounting)."""
    out = Energy(energy.n, energy.external, energy.internal, energy.viscous)
    out.tension, out.compression = energy.tension.copy(), energy.compression.copy()
    return out


def account(energy: Energy, system: System, result, q, lam, f_old, f_hat,
             viscosity: float = 0.0) -> None:
    """Add a converged step from (q, lam, f_old, system.state) to ``result`` to the sums."""
    dq = result.q - q
    external = 0.5 * (lam + result.lam) * float(f_hat @ dq)
    internal = 0.5 * float((f_old + result.f_int) @ dq)
    energy.external += external
    energy.internal += internal
    if viscosity > 0:       # what the facets did not take went into the damping
        energy.viscous += external - internal
    # _book_dissipation(_point_work(...)) in a compiled loop (kernels.book_step: the same
    # sums in the same order; numpy's ~15 array operations were a third of an explicit step)
    from ..mechanics.kernels import book_step

    p, old, new = system.model.params, system.state, result.state
    w = system.model.kin.weight[system.points]
    book_step(w, p.E0, p.Ed_ratio * p.E0, p.alpha * p.E0, old.eps_N, old.eps_T, old.sigma_N,
              old.sigma_T, new.eps_N, new.eps_T, new.sigma_N, new.sigma_T, new.yielded,
              elastic_energy(system, old), np.empty(len(w)), energy.tension,
              energy.compression)


def _point_work(w, old, new) -> np.ndarray:
    """Work per point (N mm per mm) of the trapezoid of the stresses over old -> new."""
    return w * 0.5 * ((old.sigma_N + new.sigma_N) * (new.eps_N - old.eps_N)
                      + (old.sigma_T + new.sigma_T) * (new.eps_T - old.eps_T))


def _book_dissipation(energy: Energy, system: System, work, new) -> None:
    """Add a step's facet work less its change of stored energy (from system.state to
    ``new``) to the tension or compression dissipation of each point."""
    d = work - (elastic_energy(system, new) - elastic_energy(system, system.state))
    tension = new.eps_N > 0
    energy.tension += np.where(tension, d, 0.0)
    energy.compression += np.where(tension, 0.0, d)


def elastic_energy(system: System, state) -> np.ndarray:
    """Stored energy per point (N mm per mm thickness) of ``state``."""
    from ..mechanics.kernels import stored_into

    p = system.model.params
    w = system.model.kin.weight[system.points]
    out = np.empty(len(w))
    stored_into(w, p.E0, p.Ed_ratio * p.E0, p.alpha * p.E0, state.eps_N, state.sigma_N,
                state.sigma_T, state.yielded, out)
    return out


def elastic_energy_reference(system: System, state) -> np.ndarray:
    """``elastic_energy`` in numpy (the compiled loop's oracle, tests/test_law_kernel.py)."""
    p = system.model.params
    w = system.model.kin.weight[system.points]
    EN = np.where(state.yielded & (state.eps_N <= 0), p.Ed_ratio * p.E0, p.E0)
    return 0.5 * w * (state.sigma_N**2 / EN + state.sigma_T**2 / (p.alpha * p.E0))


def stored_energy(system: System, q: np.ndarray) -> float:
    """The stored elastic energy (N mm per mm) of the committed state at q, all ranks: the
    facets' and, around a lattice zone, the continuum's (1/2 q^T K_c q, exact)."""
    total = system.assembler.sum_over_ranks(elastic_energy(system, system.state).sum())
    region = system.model.region
    return total + (region.energy(q) if region is not None else 0.0)


def account_path(energy: Energy, system: System, result, q, lam, f_hat,
                 substeps: int = 16) -> None:
    """As ``account``, with the facets' work integrated along the straight strain path of the
    step in ``substeps`` law increments (midpoint stresses) instead of the trapezoid of its
    end stresses: across a jump (a crack losing its stress in one step) the trapezoid counts
    half the drop as work that the law never did."""
    model = system.model
    dq = result.q - q
    energy.external += 0.5 * (lam + result.lam) * float(f_hat @ dq)
    work = path_work(system, system.assembler.strains(q), system.assembler.strains(result.q),
                     substeps)
    energy.internal += system.assembler.sum_over_ranks(work.sum())
    region = model.region
    if region is not None:      # the continuum's work: its change of energy, exact
        energy.internal += region.energy(result.q) - region.energy(q)
    _book_dissipation(energy, system, work, result.state)


def path_work(system: System, e0, e1, substeps: int = 16) -> np.ndarray:
    """The facets' work per point (N mm per mm) along the straight strain path e0 -> e1 (each
    (eps_N, eps_T, eps_V) at this rank's points) in ``substeps`` law increments from the
    committed state, the trapezoid of each increment's stresses. Compiled
    (law_kernel.path_work, ``path_work_reference`` to the bit: the reference's 16 law calls
    a marked step, their arrays and trapezoids, took ~0.05 s more of bench_step_work.py's
    1.6 s of other work)."""
    from ..mechanics import law_kernel
    from ..mechanics.model import law_inputs

    s = system.state
    c, elastic, contact, *per_point = law_inputs(system.model)
    work = np.zeros(len(system.points))
    law_kernel.path_work(c, elastic, contact, np.asarray(system.points), *per_point,
                         *(np.ascontiguousarray(e, dtype=float) for e in (*e0, *e1)),
                         s.eps_N, s.eps_T, s.sigma_N, s.sigma_T, s.eps_N_max, s.eps_T_max,
                         s.yielded, s.eps_T_slip, system.model.kin.weight[system.points],
                         substeps, work)
    return work


def path_work_reference(system: System, e0, e1, substeps: int = 16) -> np.ndarray:
    """``path_work`` in numpy, ``substeps`` calls of the law (the code it replaced: its
    oracle in tests/test_law_kernel.py)."""
    from ..mechanics.model import evaluate

    model, pts = system.model, system.points
    state = system.state
    w = model.kin.weight[pts]
    work = np.zeros(len(pts))
    for k in range(1, substeps + 1):
        t = k / substeps
        eps = tuple(a + t * (b - a) for a, b in zip(e0, e1))
        new = evaluate(model, eps, state, pts, "none").state
        work += _point_work(w, state, new)
        state = new
    return work
