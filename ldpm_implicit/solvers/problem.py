"""The problem a step scheme follows: the system, its gauges and masses, built once.

``make_problem`` is the one set-up that the pipeline (through a scene, pipeline.path_problem),
the tests and the benchmarks share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mechanics.model import Model
from ..tessellation.lattice import Lattice
from .static import System, make_system

CONCRETE_DENSITY = 2.4e-9   # t/mm^3 (N, mm, s units): the cells' mass density


@dataclass
class PathProblem:
    """A loaded lattice ready to be stepped: ``system`` (model, assembler, solver, facet
    state), the specimen's ``height`` and ``width`` (mm: the axial strain is the platen
    displacement over ``height``, the gauge strain the gauge over ``width``), ``gauge``: the
    (n_dofs,) DOF combination an indirect control follows (None: none), ``report``: the one
    reported each step (None: ``gauge``), ``masses``: the (n_dofs,) lumped masses (explicit
    dynamics, IMPL-EX's dynamic passages), ``density`` (t/mm^3) they were made with."""

    system: System
    height: float
    width: float
    gauge: np.ndarray | None = None
    report: np.ndarray | None = None
    masses: np.ndarray | None = None
    density: float = CONCRETE_DENSITY

    @property
    def reported(self) -> np.ndarray | None:
        """The gauge each step reports."""
        return self.report if self.report is not None else self.gauge

    def destroy(self) -> None:
        self.system.destroy()


def lumped_masses(lattice: Lattice, density: float = CONCRETE_DENSITY) -> np.ndarray:
    """(n_dofs,) masses of (u, v, theta) per body: m = rho A, m, J = m A / (2 pi) for the
    cells (the disc of the cell's area); the platens 0."""
    m = density * lattice.cell_area
    out = np.zeros(3 * (lattice.n_cells + 2))
    out[0:3 * lattice.n_cells:3] = m
    out[1:3 * lattice.n_cells:3] = m
    out[2:3 * lattice.n_cells:3] = m * lattice.cell_area / (2 * np.pi)
    return out


def make_problem(model: Model, lattice: Lattice, gauge: np.ndarray | None = None,
                 report: np.ndarray | None = None, petsc_options: dict | None = None,
                 density: float = CONCRETE_DENSITY, height: float | None = None,
                 width: float | None = None) -> PathProblem:
    """The problem of ``model`` (force-controlled, mechanics.model.force_controlled) on
    ``lattice``: its PETSc system (``petsc_options``), gauges and lumped masses. height and
    width default to the lattice's."""
    return PathProblem(make_system(model, petsc_options),
                       lattice.height if height is None else height,
                       lattice.width if width is None else width,
                       gauge, report, lumped_masses(lattice, density), density)
