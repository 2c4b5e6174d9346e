"""What a scene is: the protocol the pipeline reads a test set-up through."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..mechanics.model import Model
from ..mechanics.params import Material
from ..solvers.problem import PathProblem
from ..tessellation.lattice import Lattice
from ..tomltable import Table


class Scene(Protocol):
    """A test set-up. ``kinds``: the ``[loading] kind`` values it serves; ``columns``: the
    names of its three curve.csv measures (the loading direction's strain and stress and
    the gauge's strain, in that order) and ``column_docs`` their meanings and units."""

    kinds: tuple[str, ...]
    columns: tuple[str, str, str]
    column_docs: dict[str, str]

    def parse(self, t: Table) -> Any:
        """The scene's settings from the case file's [loading] table (unknown keys refused):
        a frozen dataclass whose ``kind`` is the scene's (the pipeline finds the scene by
        it)."""

    def model(self, lattice: Lattice, material: Material, loading: Any,
              elastic: bool = False) -> Model:
        """The lattice under the scene's boundary conditions (platens, supports)."""

    def problem(self, lattice: Lattice, material: Material, loading: Any, band: float,
                petsc_options: dict | None = None) -> PathProblem:
        """The force-controlled problem a step scheme follows: the model, its gauges (the
        control's and the reported one; ``band``: mm, the width gauges average over) and
        the stop measures' lengths (PathProblem.height, width)."""

    def row(self, record, height: float, width: float) -> tuple[float, ...]:
        """The three curve measures of a StepRecord (height, width: the PathProblem's)."""


def gauge_row(record, height: float, width: float) -> tuple[float, float, float]:
    """The platen displacement over ``height``, the force over ``width`` and the gauge over
    ``width``: a strain, a stress (MPa) and a gauge strain."""
    return (record.displacement / height, record.force / width, record.gauge / width)


def load_row(record, height: float, width: float) -> tuple[float, float, float]:
    """A load scene's curve measures (a beam's, a disk's): the load plate's displacement
    (mm), its force (N per mm of thickness) and the gauge (mm), as they are."""
    return (record.displacement, record.force, record.gauge)


# curve_summary's measures that speak of a uniaxial stress and strain: a load scene drops them
UNIAXIAL_MEASURES = ("peak_stress", "strain_at_peak", "E_apparent", "post_peak_energy",
                     "softening_modulus_lateral", "energy_to_20pct_post_peak",
                     "reached_20pct_post_peak")


def load_measures(measures: dict, rows, keep: tuple[str, ...] = ()) -> tuple[dict, int]:
    """curve_summary's ``measures`` of a load scene's curve ``rows`` (load_row's columns):
    without the uniaxial ones (but those in ``keep``), with ``peak_load`` (N/mm) and
    ``stiffness`` (the first step's secant, N/mm per mm); and the peak's row."""
    load = [r[2] for r in rows]
    k = int(np.argmax(load))
    out = {key: v for key, v in measures.items()
           if key not in UNIAXIAL_MEASURES or key in keep}
    out["peak_load"] = float(load[k])
    out["stiffness"] = (float(load[1] / rows[1][1]) if len(rows) > 1 and rows[1][1]
                        else None)
    return out, k


def mean_u_difference(centres: np.ndarray, right: np.ndarray, left: np.ndarray,
                      n_cells: int) -> np.ndarray:
    """The (n_dofs,) DOF combination: mean u of the cells ``right`` minus the cells ``left``
    (boolean masks over the cells)."""
    g = np.zeros(3 * (n_cells + 2))
    g[3 * np.flatnonzero(right)] = 1.0 / max(right.sum(), 1)
    g[3 * np.flatnonzero(left)] -= 1.0 / max(left.sum(), 1)
    return g
