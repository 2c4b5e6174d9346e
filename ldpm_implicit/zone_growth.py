"""A run whose zone of particles grows (``[model] grow``; the rules and the state's
transfer: continuum/grow.py): what path_run asks of it after each accepted step
(``check``, which raises ``Grow`` with the last accepted step's loop), the wider zone's
specimen and problem with the Newton loop moved onto it (``grow``), the zone a resumed run
rebuilds (``rebuild``) and the growths' report (``report``)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace

import numpy as np

from .continuum.grow import (
    MAX_GROWTHS,
    Growth,
    cell_map,
    per_point,
    point_map,
    transfer_q,
    transfer_state,
)
from .continuum.zone import Zone, strip_lattice
from .mechanics.facet_law import TensionConstants, tensile_damage
from .solvers.controls import displacement_control
from .solvers.energy import Energy, account, stored_energy
from .solvers.newton import newton_step
from .solvers.newton_path import NEWTON_LOOP
from .solvers.newton_settings import FORCE_FLOOR
from .solvers.static import respond

# how each of the Newton loop's per-DOF or per-point names moves onto a new lattice; the
# others are scalars, lists and dicts of the path, kept as they are
MOVED = {"q", "f_old", "predictor_D", "damage_old", "energy", "prev_increment", "growth",
         "gauge", "state", "held"}


class Grow(Exception):
    """The continuum's stress reached the limit at ``step``: the run goes on from ``loop``
    (the last accepted step's, None: the start) on the strip about mid-span of half-width
    ``half`` (mm)."""

    def __init__(self, step: int, half: float, s1: float, loop: dict | None):
        super().__init__(f"step {step}: the continuum reached {s1:.3g} MPa")
        self.step, self.half, self.s1, self.loop = step, half, s1, loop


def snapshot(loop: dict) -> dict:
    """A copy of a loop's state that the steps after it leave alone (its records are never
    changed once appended: a shallow copy of their list)."""
    return {k: list(v) if k == "records" else copy.deepcopy(v) for k, v in loop.items()}


@dataclass
class ZoneGrowth:
    """The growth of a run's zone: the case, the whole specimen's aggregates, the first
    zone, the continuum's constants and element size (kept as the zone grows: one
    material), and the growths so far (``events``)."""

    case: object
    whole: object
    zone: Zone
    constants: object
    size: float
    events: list = field(default_factory=list)
    first: Zone | None = None

    def __post_init__(self):
        self.first = self.first or self.zone

    def rules(self) -> Growth:
        case = self.case
        return Growth(self.zone, case.model.threshold * case.material.params.sigma_t,
                      2.0 * case.aggregates.d_max, case.spacing(), case.specimen.width)

    def check(self, step: int, lattice, q: np.ndarray, previous: dict | None) -> None:
        """Raise Grow where the continuum's measure reached the limit at this step."""
        region = lattice.continuum
        if region is None or not region.sides or len(self.events) >= MAX_GROWTHS:
            return
        rules = self.rules()
        half = rules.hot_half_width(region, q)
        if half is not None:
            raise Grow(step, half, region.max_principal(q), previous)

    def specimen(self, zone: Zone):
        """(lattice, meso, summary) of ``zone``'s strip."""
        return strip_lattice(self.case, zone, self.whole, self.constants, self.size)

    def rebuild(self, events: list):
        """A resumed run's zone: the last of ``events`` (a checkpoint's); (lattice, meso) or
        None where it never grew."""
        if not events:
            return None
        self.events = [dict(e) for e in events]
        last = events[-1]
        self.zone = replace(self.zone, x0=last["x0_mm"], x1=last["x1_mm"])
        lattice, meso, _ = self.specimen(self.zone)
        return lattice, meso

    def grow(self, exc: Grow, problem, lattice, make_problem, iteration, t_start: float):
        """The wider zone's (problem, lattice, meso) and the loop moved onto it (None:
        from the start); ``make_problem(lattice)``: the case's PathProblem on it. Its event
        says what the transfer changed, what it cost (``cost_s``: the strip's lattice, its
        system, the transfer and the rebalance) and when (``at_s``: since ``t_start``)."""
        import time

        t0 = time.perf_counter()
        zone = self.rules().grown(exc.half)
        new_lattice, meso, info = self.specimen(zone)
        new_problem = make_problem(new_lattice)
        loop, moved = None, {}
        if exc.loop is not None:
            loop, moved = transfer_loop(exc.loop, problem, lattice, new_problem, new_lattice,
                                        iteration)
        self.zone = zone
        self.events.append({
            "step": exc.step, "redone_from": exc.step - 1, "continuum_MPa": exc.s1,
            "x0_mm": zone.x0, "x1_mm": zone.x1,
            "share_of_specimen": zone.width / self.case.specimen.width,
            "n_cells": info["n_cells"], "bearing_bodies": info["bearing_bodies"],
            "continuum_elements": info["continuum_elements"], **moved,
            "cost_s": time.perf_counter() - t0, "at_s": time.perf_counter() - t_start})
        return new_problem, new_lattice, meso, loop

    def report(self) -> dict:
        """summary.json's zone: growths and the zone at the end."""
        return {"grew": len(self.events), "growth": list(self.events),
                "final_x0_mm": self.zone.x0, "final_x1_mm": self.zone.x1,
                "final_share_of_specimen": self.zone.width / self.case.specimen.width}


def transfer_loop(loop: dict, problem, lattice, new_problem, new_lattice, iteration):
    """The Newton loop ``loop`` on ``lattice`` moved onto ``new_lattice`` (continuum/grow.py)
    and brought into balance at the same load point's displacement; (loop, what the
    transfer changed: cells kept and new, points kept, moved and new, the stored energy's
    change, the rebalance's load change and iterations)."""
    unknown = set(NEWTON_LOOP) - set(loop) | set(loop) - set(NEWTON_LOOP)
    if unknown:
        raise ValueError(f"zone growth: Newton loop names {sorted(unknown)} not known")
    cells = cell_map(lattice, new_lattice)
    match, same = point_map(lattice, new_lattice, cells)
    system, old = new_problem.system, problem.system
    model, asm = system.model, system.assembler
    free, f_hat = asm.free, model.load_direction
    q = transfer_q(lattice, new_lattice, cells, loop["q"])
    state = transfer_state(model, asm.strains(q), loop["state"], match, same)
    system.state = state
    out = {k: v for k, v in loop.items() if k not in MOVED}
    energy = Energy(len(match), loop["energy"].external, loop["energy"].internal,
                    loop["energy"].viscous)
    energy.tension = per_point(loop["energy"].tension, match)
    energy.compression = per_point(loop["energy"].compression, match)
    lost = (float(loop["energy"].tension.sum() + loop["energy"].compression.sum())
            - float(energy.tension.sum() + energy.compression.sum()))
    before = loop["records"][-1].elastic_energy
    after = stored_energy(system, q)
    dq = np.zeros(old.model.n_dofs)
    if loop["prev_increment"] is not None:
        dq[old.assembler.free] = loop["prev_increment"]
    growth = loop["growth"]
    if growth is not None:
        growth = (per_point(growth[0], match), per_point(growth[1], match), *growth[2:])
    sign = 1.0
    if new_problem.gauge is not None and problem.gauge is not None:
        sign = 1.0 if float(loop["gauge"] @ problem.gauge) >= 0 else -1.0
    # the balance at the same load point's displacement (no external work)
    lam = loop["lam"]
    f_old, res0 = respond(system, q)
    scale = max(FORCE_FLOOR * model.params.sigma_t * new_problem.width,
                loop["track"].peak)
    res = newton_step(system, q, lam, f_hat, displacement_control(f_hat[free], 0.0),
                      iteration, scale)
    predictor = res0.tangent
    if res.converged:
        account(energy, system, res, q, lam, f_old, f_hat)
        q, lam, f_old, state = res.q, res.lam, res.f_int, res.state
        system.state = state
        if res.tangent is not None:
            predictor = res.tangent
    balanced = stored_energy(system, q)
    pts = system.points
    const = TensionConstants(model.const.sigma_t[pts], model.const.H_t[pts])
    out.update(q=q, lam=lam, f_old=f_old, predictor_D=predictor, state=state, held=None,
               damage_old=tensile_damage(model.params, const, state), energy=energy,
               prev_increment=transfer_q(lattice, new_lattice, cells, dq)[free],
               growth=growth,
               gauge=None if new_problem.gauge is None else sign * new_problem.gauge)
    if out["control"].startswith("dissipation") and out["gauge"] is not None:
        # the secant dissipation takes the new body's elastic unloading for dissipation
        # (its unloading is stiffer than the old secant: a D = 93 mm beam's redone step and
        # a D = 500 mm beam's next one went onto the unloading branch): the step is redone
        # under the gauge (the CMOD, the last step's increment), then the exact dissipation
        # (the facets' own, which unloading does not give) leads on to the peak; past it
        # the run's own control comes back (the exact one crept there: a D = 500 mm beam
        # took steps of 3e-7 mm at 48 % of its peak, 120 iterations each)
        records = loop["records"]
        opened = abs(records[-1].gauge - records[-2].gauge) if len(records) > 1 else 0.0
        if opened > 0:
            out["tau"] = {**out["tau"], "indirect": opened}
            own = out["peak_control"] or out["control"]
            out["peak_control"] = own if own != "dissipation" else None
            out["control_after"], out["control"] = "dissipation", "indirect"
    kept = cells >= 0
    moved = {"cells_kept": int(kept.sum()), "cells_new": int((~kept).sum()),
             "points_kept": int(same.sum()), "points_moved": int((match >= 0).sum()
                                                                   - same.sum()),
             "points_new": int((match < 0).sum()),
             "stored_energy_before": float(before), "stored_energy_after": float(after),
             "stored_energy_rebalanced": float(balanced),
             "dissipation_lost": lost,
             "rebalanced": bool(res.converged), "rebalance_iterations": int(res.iterations),
             "load_before": float(loop["lam"]), "load_after": float(lam)}
    return out, moved
