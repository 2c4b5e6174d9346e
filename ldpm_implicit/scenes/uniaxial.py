"""Uniaxial compression and tension of a rectangle between two platens (the paper's scene):
the top platen loaded along y, the bottom one fixed; platens bonded (no slip), frictionless
or frictional (Coulomb); the lateral expansion measured on the cells near the two side faces."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CaseError
from ..io.curves import SCENE_COLUMNS
from ..mechanics.loading import LOADINGS, PLATENS, Loading
from ..mechanics.model import Model, build_model, force_controlled
from ..mechanics.params import Material
from ..solvers.problem import PathProblem, make_problem
from ..tessellation.lattice import Lattice
from ..tomltable import Table
from .base import gauge_row, mean_u_difference


@dataclass(frozen=True)
class LoadingCase:
    """The case file's [loading] of a uniaxial test: kind compression | tension, platens
    frictionless | bonded | friction (Coulomb, ``friction`` = mu in [0, 1]), displacement:
    magnitude of the top platen's final displacement (mm, > 0; an elastic run's)."""

    kind: str
    platens: str
    displacement: float
    friction: float = field(default=0.0, metadata={"hash_default": True})

    def loading(self) -> Loading:
        return Loading(self.kind, self.platens, self.friction)


def lateral_gauge(lattice: Lattice, band: float) -> np.ndarray:
    """Mean u of the cells within ``band`` of the right face minus those near the left face:
    the specimen's lateral expansion (mm)."""
    c = lattice.centres
    return mean_u_difference(c, c[:, 0] > lattice.width - band, c[:, 0] < band,
                             lattice.n_cells)


class Uniaxial:
    """The uniaxial scene: compression or tension between platens (see the module doc)."""

    kinds = LOADINGS
    columns = SCENE_COLUMNS
    column_docs = {
        "axial_strain": "platen displacement / height, positive in the loading direction",
        "axial_stress": "MPa: platen force / width, positive in the loading direction "
                        "(compression positive in a compression run)",
        "lateral_strain": "lateral expansion / width (the cells within d_max of the side "
                          "faces)"}

    def parse(self, t: Table) -> LoadingCase:
        kind = t.choice("kind", LOADINGS)
        platens = t.choice("platens", PLATENS, "frictionless")
        displacement = t.number("displacement", 0.0, lo=0.0, unit="mm")
        if platens == "friction":
            friction = t.number("friction", lo=0.0, hi=1.0, unit="(Coulomb coefficient)")
        elif "friction" in t.data:
            raise CaseError(f"{t.name('friction')}: only with platens = \"friction\" (here "
                            f"{platens!r})")
        else:
            friction = 0.0
        t.finish()
        return LoadingCase(kind, platens, displacement, friction)

    def solver_defaults(self, loading: LoadingCase) -> dict:
        """Tension follows Gutierrez's secant dissipation: on a bonded 50 x 100 mm specimen
        (3-6 mm, seed 31) the exact form took 113 steps and 56 s (at 1c4ed50 it stopped at
        step 42 on a wrong branch), the secant one 33 steps and 4.5 s to the same 20 %
        post-peak, both in balance (peaks 2.86 and 2.83 MPa)."""
        return {"control": "dissipation_secant"} if loading.kind == "tension" else {}

    def model(self, lattice: Lattice, material: Material, loading: LoadingCase,
              elastic: bool = False) -> Model:
        return build_model(lattice, material.params, loading.loading(), elastic=elastic,
                           volumetric=material.volumetric)

    def problem(self, lattice: Lattice, material: Material, loading: LoadingCase,
                band: float, petsc_options: dict | None = None) -> PathProblem:
        model = force_controlled(self.model(lattice, material, loading))
        gauge = lateral_gauge(lattice, band)
        return make_problem(model, lattice, gauge, gauge, petsc_options)

    def row(self, record, height: float, width: float) -> tuple[float, float, float]:
        return gauge_row(record, height, width)


UNIAXIAL = Uniaxial()
