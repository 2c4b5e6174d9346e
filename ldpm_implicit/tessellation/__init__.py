"""Stage 3: tessellation of a mesostructure into cells and facets (the Lattice)."""

from __future__ import annotations

import time
from typing import Protocol

from ..geometry.placement import Mesostructure
from .classic import classic_tessellation
from .grid import grid_tessellation
from .inputs import Tessellation
from .lattice import BOTTOM, TOP, Lattice


class TessellationInputs(Protocol):
    """What the tessellation reads of a case (config.Case is one)."""

    tessellation: Tessellation

    def spacing(self) -> float: ...


def tessellate(case: TessellationInputs, meso: Mesostructure, method: str | None = None
               ) -> Lattice:
    """The case's tessellation (or ``method``), with its wall time in ``info["time_s"]``."""
    t0 = time.perf_counter()
    method = method or case.tessellation.method
    if method == "classic" and meso.shape != "rectangle":
        from ..errors import CaseError

        raise CaseError(f"[tessellation] method = \"classic\": rectangles only (this specimen "
                        f"is a {meso.shape}); the grid tessellation handles it")
    if method == "classic":
        lattice = classic_tessellation(meso)
    else:
        t = case.tessellation
        knee = float("inf") if t.straight_facets else t.knee_tolerance
        lattice = grid_tessellation(meso, case.spacing(), knee_tolerance=knee)
    lattice.info["time_s"] = time.perf_counter() - t0
    return lattice


__all__ = ["BOTTOM", "TOP", "Lattice", "classic_tessellation", "grid_tessellation",
           "tessellate"]
