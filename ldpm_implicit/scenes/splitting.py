"""Splitting (Brazilian) test of a disk: ``[specimen] shape = "disk"`` of ``diameter`` D,
loaded across its vertical diameter through two flat bearing strips of ``strip_width`` b
(the bottom one fixed, the top one moved down); the strips carry no tension and hold the
disk in shear (no slip: what stops its rigid rotation). The crack opens the horizontal
diameter: its change (the mean horizontal displacement of the cells within d_max of the
right end of the diameter minus those at the left end) is the scene's gauge and the
indirect control's. Plane model, unit thickness: the load P is in N per mm of thickness and
the splitting strength f_st = 2 P_max / (pi D) (MPa)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CaseError
from ..mechanics.loading import Loading
from ..mechanics.model import Model, build_model, force_controlled
from ..mechanics.params import Material
from ..solvers.problem import PathProblem, make_problem
from ..tessellation.lattice import Lattice
from ..tessellation.supports import add_bearings
from ..tomltable import Table
from .base import load_measures, load_row, mean_u_difference

KIND = "splitting"


@dataclass(frozen=True)
class SplittingCase:
    """[loading] of a splitting test (mm): ``strip_width`` b of the two bearing strips;
    ``displacement``: the top strip's final displacement of an elastic run (> 0)."""

    kind: str
    strip_width: float
    displacement: float = 0.0

    def loading(self) -> Loading:
        return Loading("compression", "bonded")

    def strip(self, diameter: float) -> tuple[tuple[float, float], ...]:
        return ((0.5 * (diameter - self.strip_width), 0.5 * (diameter + self.strip_width)),)


def diameter_gauge(lattice: Lattice, band: float) -> np.ndarray:
    """The (n_dofs,) combination that is the horizontal diameter's change (mm): the mean u of
    the cells within ``band`` of the nearest one to its right end minus the same at its
    left end."""
    c = lattice.centres
    r = 0.5 * lattice.width
    masks = []
    for end in ((2 * r, r), (0.0, r)):
        d = np.hypot(c[:, 0] - end[0], c[:, 1] - end[1])
        masks.append(d <= d.min() + band)
    return mean_u_difference(c, masks[0], masks[1], lattice.n_cells)


class Splitting:
    """The splitting scene (see the module doc)."""

    kinds = (KIND,)
    shapes = ("disk",)
    columns = ("displacement", "load", "opening")
    column_docs = {
        "displacement": "mm: the top strip's displacement (downwards positive)",
        "load": "N per mm of thickness: the strips' force",
        "opening": "mm: the change of the horizontal diameter (the cells within d_max of "
                   "its two ends)"}
    curve_plot = ("opening", "load", "diameter's opening (mm)", "load P (N/mm)")

    def parse(self, t: Table) -> SplittingCase:
        t.choice("kind", self.kinds)
        strip = t.number("strip_width", lo=0.0, lo_open=True, unit="mm")
        displacement = t.number("displacement", 0.0, lo=0.0, unit="mm")
        t.finish()
        return SplittingCase(KIND, strip, displacement)

    def check(self, loading: SplittingCase, specimen) -> None:
        if specimen.shape != "disk":
            raise CaseError("[loading] kind = \"splitting\": needs [specimen] shape = "
                            "\"disk\" (with a diameter)")
        if loading.strip_width > 0.5 * specimen.width:
            raise CaseError(f"[loading] strip_width = {loading.strip_width:g}: must be at "
                            f"most half the diameter ({0.5 * specimen.width:g} mm)")

    def solver_defaults(self, loading: SplittingCase) -> dict:
        """IMPL-EX under the indirect control on the diameter: on three 100 mm disks (4-8 mm,
        seeds 1-3) it completed all to 20 % post-peak (f_st 2.53, 2.49, 3.03 MPa, 9-13 s);
        Newton under the secant dissipation stalled after the peak on seeds 2 and 3 and on
        seed 1 turned down at 342 N/mm where the indirect control's path rose on to a peak
        of 391 (Newton, stalled after it) and 398 N/mm (IMPL-EX)."""
        return {"scheme": "implex", "control": "indirect"}

    def boundary(self, lattice: Lattice, loading: SplittingCase) -> Lattice:
        strip = loading.strip(lattice.width)
        return add_bearings(lattice, strip, strip)

    def model(self, lattice: Lattice, material: Material, loading: SplittingCase,
              elastic: bool = False) -> Model:
        return build_model(lattice, material.params, loading.loading(), elastic=elastic,
                           volumetric=material.volumetric, unilateral=True)

    def problem(self, lattice: Lattice, material: Material, loading: SplittingCase,
                band: float, petsc_options: dict | None = None) -> PathProblem:
        model = force_controlled(self.model(lattice, material, loading))
        gauge = diameter_gauge(lattice, band)
        return make_problem(model, lattice, gauge, gauge, petsc_options)

    row = staticmethod(load_row)

    def curve_measures(self, measures: dict, rows, loading: SplittingCase, width: float,
                       height: float) -> dict:
        """summary.json's measures of a splitting run: the peak load and f_st."""
        out, k = load_measures(measures, rows, keep=("reached_20pct_post_peak",))
        out.update({"splitting_strength": 2.0 * out["peak_load"] / (np.pi * width),
                    "displacement_at_peak": float(rows[k][1]),
                    "opening_at_peak": float(rows[k][3])})
        return out


SPLITTING = Splitting()
