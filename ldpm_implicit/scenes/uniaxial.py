"""Uniaxial compression and tension of a rectangle between two platens (the paper's scene):
the top platen loaded along y, the bottom one fixed; platens bonded (no slip) or
frictionless; the lateral expansion measured on the cells near the two side faces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    frictionless | bonded, displacement: magnitude of the top platen's final displacement
    (mm, > 0; an elastic run's)."""

    kind: str
    platens: str
    displacement: float

    def loading(self) -> Loading:
        return Loading(self.kind, self.platens)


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
        t.finish()
        return LoadingCase(kind, platens, displacement)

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
