"""The tessellation's inputs, the case file's ``[tessellation]`` (lengths in mm)."""

from __future__ import annotations

from dataclasses import dataclass

from ..tomltable import Table


@dataclass(frozen=True)
class Tessellation:
    """method: "grid" (the paper's, section 4) or "classic" (Delaunay cells, section 2).

    spacing: grid spacing h in mm (None: chosen from the scene, see default_spacing);
    knee_tolerance: mm (None: = spacing) before a facet bends; straight_facets: the paper's
    single straight segment per facet, no knees.
    """

    method: str = "grid"
    spacing: float | None = None
    knee_tolerance: float | None = None
    straight_facets: bool = False


def parse_tessellation(t: Table, width: float, height: float) -> Tessellation:
    method = t.choice("method", ("grid", "classic"), "grid")
    limit = min(width, height) / 4.0
    spacing = t.number("spacing", None, lo=0.0, hi=limit, lo_open=True, unit="mm")
    knee = t.number("knee_tolerance", None, lo=0.0, lo_open=True, unit="mm")
    straight = t.get("straight_facets", bool, False)
    t.finish()
    return Tessellation(method, spacing, knee, straight)
