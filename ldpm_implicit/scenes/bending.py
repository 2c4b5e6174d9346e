"""Three-point bending of a (notched) beam, the test of a concrete's fracture energy and of
the size effect: the specimen's width is the beam's length L, its height the depth D; two
supports at x = (L -+ S)/2 and the load at mid-span act through rigid bearings of
``bearing_width`` that carry no tension and no shear (the facets under each strip,
tessellation/supports.py); a sawn notch of ``[notch] depth`` a0 rises from the bottom face
at mid-span. The crack mouth's opening (CMOD, the relative horizontal displacement of the
notch's two lips at the bottom face) is its gauge: ``control = "cmod"`` follows it, as
laboratories run the test; the default control is the dissipation (solver_defaults says
why), the load point's displacement is the other choice.

Plane model, unit thickness: the load P is in N per mm of thickness; the nominal strength
sigma_N = 3 P S / (2 D^2) (MPa) and the work of fracture W / (D - a0) (N/mm), W = int P
d(delta) the load's work (the supports do none)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CaseError
from ..mechanics.loading import Loading
from ..mechanics.model import Model, build_model, force_controlled
from ..mechanics.params import Material
from ..solvers.problem import PathProblem, make_problem
from ..tessellation.lattice import Lattice
from ..tessellation.supports import cut_notch, restrict_platens
from ..tomltable import Table
from .base import load_measures, load_row

KIND = "three_point_bending"
NOTCH_WIDTH = 2.0        # mm: a saw cut's width, the default of [notch] width


@dataclass(frozen=True)
class BendingCase:
    """[loading] of a three-point bending test (mm): ``span`` S between the supports'
    centres, ``bearing_width`` of the supports and the load plate, ``notch_depth`` a0 and
    ``notch_width`` (from [notch]; a0 = 0: unnotched), ``displacement``: the load point's
    final displacement of an elastic run (> 0)."""

    kind: str
    span: float
    bearing_width: float
    notch_depth: float = 0.0
    notch_width: float = NOTCH_WIDTH
    displacement: float = 0.0

    def loading(self) -> Loading:
        return Loading("compression", "frictionless")

    def supports(self, length: float) -> tuple[tuple[float, float], ...]:
        """The two supports' strips on the bottom face (x ranges, mm)."""
        half = 0.5 * self.bearing_width
        return tuple((c - half, c + half) for c in (0.5 * (length - self.span),
                                                     0.5 * (length + self.span)))

    def load_plate(self, length: float) -> tuple[tuple[float, float], ...]:
        half = 0.5 * self.bearing_width
        return ((0.5 * length - half, 0.5 * length + half),)


def mouth_gauge(lattice: Lattice, loading: BendingCase, band: float) -> np.ndarray:
    """The (n_dofs,) combination that is the CMOD (mm): the mean horizontal displacement at
    the right lip (L/2 + w/2, 0) of the cells on its side within ``band`` of it (their rigid
    motion taken to the lip: u - theta (y_lip - y_c)), minus the same at the left lip."""
    c = lattice.centres
    x_mid = 0.5 * lattice.width
    g = np.zeros(3 * (lattice.n_cells + 2))
    for side in (1.0, -1.0):
        lip = np.array([x_mid + side * 0.5 * loading.notch_width, 0.0])
        on_side = side * (c[:, 0] - x_mid) > 0
        d = np.hypot(*(c - lip).T)
        near = on_side & (d <= band)
        if not np.any(near):
            near = on_side & (d == d[on_side].min())
        k = np.flatnonzero(near)
        g[3 * k] += side / k.size
        g[3 * k + 2] += side * c[k, 1] / k.size    # u at y = 0: u_c - theta (0 - y_c)
    return g


class ThreePointBending:
    """The bending scene (see the module doc)."""

    kinds = (KIND,)
    tables = ("notch",)
    columns = ("deflection", "load", "cmod")
    column_docs = {
        "deflection": "mm: the load plate's displacement (downwards positive; the supports "
                      "are fixed)",
        "load": "N per mm of thickness: the load plate's force",
        "cmod": "mm: crack mouth opening, the notch lips' relative horizontal displacement "
                "at the bottom face"}
    curve_plot = ("cmod", "load", "CMOD (mm)", "load P (N/mm)")

    def parse(self, t: Table, notch: Table | None = None) -> BendingCase:
        t.choice("kind", self.kinds)
        span = t.number("span", lo=0.0, lo_open=True, unit="mm")
        bearing = t.number("bearing_width", lo=0.0, lo_open=True, unit="mm")
        displacement = t.number("displacement", 0.0, lo=0.0, unit="mm")
        t.finish()
        depth, width = 0.0, NOTCH_WIDTH
        if notch is not None:
            depth = notch.number("depth", 0.0, lo=0.0, unit="mm")
            width = notch.number("width", NOTCH_WIDTH, lo=0.0, lo_open=True, unit="mm")
            notch.finish()
        return BendingCase(KIND, span, bearing, depth, width, displacement)

    def check(self, loading: BendingCase, specimen) -> None:
        """The set-up against the beam's size (the specimen's width L and height D)."""
        width, height = specimen.width, specimen.height
        if loading.span + loading.bearing_width > width:
            raise CaseError(f"[loading] span = {loading.span:g}: with bearing_width = "
                            f"{loading.bearing_width:g} the supports must lie on the beam "
                            f"(span + bearing_width <= [specimen] width = {width:g} mm)")
        if loading.bearing_width >= 0.5 * loading.span:
            raise CaseError(f"[loading] bearing_width = {loading.bearing_width:g}: must be "
                            f"below half the span ({0.5 * loading.span:g} mm)")
        if loading.notch_depth >= 0.9 * height:
            raise CaseError(f"[notch] depth = {loading.notch_depth:g}: must be below 0.9 x "
                            f"the depth ([specimen] height = {height:g} mm)")
        if loading.notch_width >= loading.span - loading.bearing_width:
            raise CaseError(f"[notch] width = {loading.notch_width:g}: must be below the "
                            "clear span between the supports")

    def solver_defaults(self, loading: BendingCase) -> dict:
        """Newton under Gutierrez's secant dissipation control to 5 % of the peak, or a
        CMOD of D / 100 (the work of fracture wants the tail; where the load stalls on a
        residual plateau the CMOD ends it). Measured on the quick size-effect beams
        (cases/size_effect.py, D = 20, 40, 80 mm): under "cmod" the Newton steps stalled
        (no convergence down to steps of 1e-7 mm) at 41 % and 10 % post-peak on D = 40 and
        80; IMPL-EX under "cmod" completes with peaks 1.1-2.1 % above Newton's that do not
        converge away as its target is halved; "dissipation_secant" completes all three in
        balance (docs/validation.md)."""
        return {"control": "dissipation_secant", "stop_post_peak": 0.05,
                "max_lateral_strain": 0.01}

    def boundary(self, lattice: Lattice, loading: BendingCase) -> Lattice:
        """Platen facets only under the supports and the load plate; the notch cut."""
        lat = restrict_platens(lattice, loading.supports(lattice.width),
                               loading.load_plate(lattice.width))
        return cut_notch(lat, 0.5 * lattice.width, loading.notch_depth)

    def model(self, lattice: Lattice, material: Material, loading: BendingCase,
              elastic: bool = False) -> Model:
        # frictionless bearings: the beam's horizontal drift pinned under the load plate
        return build_model(lattice, material.params, loading.loading(), elastic=elastic,
                           volumetric=material.volumetric,
                           pin_at=(0.5 * lattice.width, lattice.height), unilateral=True)

    def problem(self, lattice: Lattice, material: Material, loading: BendingCase,
                band: float, petsc_options: dict | None = None) -> PathProblem:
        model = force_controlled(self.model(lattice, material, loading))
        gauge = mouth_gauge(lattice, loading, band)
        # lengths of the stop measures: the depth for the deflection, and for the force
        # scale sigma_t x length, the depth too
        return make_problem(model, lattice, gauge, gauge, petsc_options,
                            height=lattice.height, width=lattice.height)

    def zone(self, loading: BendingCase, specimen, d_max: float, threshold: float):
        """The a-priori zone of particles (``[model] adaptive``): a full-height strip about
        mid-span from an elastic pre-solve of the beam (continuum/presolve.py), and the
        bearings outside it, which hold the continuum: a continuum.zone.Zone."""
        from ..continuum.presolve import bending_presolve
        from ..continuum.zone import Zone

        L, D = specimen.width, specimen.height
        pre = bending_presolve(L, D, loading.supports(L), loading.load_plate(L),
                               loading.notch_depth, loading.notch_width, d_max, threshold)
        return Zone(pre.x0, pre.x1, loading.supports(L), (), pre)

    row = staticmethod(load_row)

    def curve_measures(self, measures: dict, rows, loading: BendingCase, width: float,
                       height: float) -> dict:
        """summary.json's measures of a bending run: peak load, nominal strength, work of
        fracture (to where the run stopped, at the load fraction said), in place of the
        uniaxial ones."""
        out, k = load_measures(measures, rows)
        peak = out["peak_load"]
        ligament = height - loading.notch_depth
        out.update({
            "deflection_at_peak": float(rows[k][1]), "cmod_at_peak": float(rows[k][3]),
            "nominal_strength": 3.0 * peak * loading.span / (2.0 * height**2),
            "work_of_fracture": float(rows[-1][5] / ligament),
            "work_of_fracture_traced": traced(rows, k),
            "work_of_fracture_stop_load_fraction": float(rows[-1][2] / peak) if peak > 0
            else None,
            "ligament": ligament})
        return out


def traced(rows, k: int, above: float = 0.2, drop: float = 0.25) -> bool:
    """Whether the softening after the peak (row ``k``) was followed: no step that dropped
    the load by more than ``drop`` x the peak from above ``above`` x the peak. A control
    that jumps from near the peak onto the unloaded branch (seen with dissipation_secant:
    99 % of the load in one step) skips the work the crack takes: the work of fracture is
    then not measured."""
    peak = rows[k][2]
    return not any(rows[j - 1][2] > above * peak and rows[j - 1][2] - rows[j][2] > drop * peak
                   for j in range(k + 1, len(rows)))


THREE_POINT_BENDING = ThreePointBending()
