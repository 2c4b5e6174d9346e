"""The case file's ``[model]``: where the specimen is particles and where an elastic
continuum (docs/adaptive.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..tomltable import Table

CONTINUA = ("plane_stress", "plane_strain")
ZONE_AGGREGATES = ("own", "whole")


@dataclass(frozen=True)
class ModelConfig:
    """``adaptive``: particles only in the zone an elastic pre-solve marks (stress measure
    >= ``threshold`` x its maximum, continuum/presolve.py), an elastic continuum elsewhere
    (false: particles everywhere, as before). ``continuum``: "plane_stress" (the lattice's
    measured plane constants as they are) or "plane_strain" (the same stiffness, reported as
    the 3D constants of a plane-strain section). ``zone_aggregates``: "own" (generated in
    the zone alone) or "whole" (the whole specimen's, those inside the zone: the aggregates
    of a full run of the same seed there)."""

    adaptive: bool = False
    threshold: float = 0.5
    continuum: str = "plane_stress"
    zone_aggregates: str = "own"

    @property
    def plane(self) -> str:
        return self.continuum.removeprefix("plane_")


def parse_model(t: Table) -> ModelConfig:
    adaptive = t.get("adaptive", bool, False)
    threshold = t.number("threshold", 0.5, lo=0.0, hi=1.0, lo_open=True)
    continuum = t.choice("continuum", CONTINUA, "plane_stress")
    source = t.choice("zone_aggregates", ZONE_AGGREGATES, "own")
    t.finish()
    return ModelConfig(adaptive, threshold, continuum, source)
