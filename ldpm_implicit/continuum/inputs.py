"""The case file's ``[model]``: where the specimen is particles and where an elastic
continuum (docs/adaptive.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CaseError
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
    of a full run of the same seed there). ``grow``: during the loading, where the
    continuum's stress measure reaches ``threshold`` x sigma_t, the zone widens there and
    the step is redone (continuum/grow.py; needs the whole specimen's aggregates). The
    first zone's threshold ``first_threshold`` (default: ``threshold``): larger, a smaller
    zone to start from, that the run grows."""

    adaptive: bool = False
    threshold: float = 0.5
    continuum: str = "plane_stress"
    zone_aggregates: str = "whole"
    grow: bool = True
    initial_threshold: float | None = None

    @property
    def plane(self) -> str:
        return self.continuum.removeprefix("plane_")

    @property
    def first_threshold(self) -> float:
        """The a-priori zone's threshold."""
        return self.threshold if self.initial_threshold is None else self.initial_threshold


def parse_model(t: Table) -> ModelConfig:
    adaptive = t.get("adaptive", bool, False)
    threshold = t.number("threshold", 0.5, lo=0.0, hi=1.0, lo_open=True)
    continuum = t.choice("continuum", CONTINUA, "plane_stress")
    source = t.choice("zone_aggregates", ZONE_AGGREGATES, "whole")
    grow = t.get("grow", bool, True)
    first = t.number("initial_threshold", threshold, lo=0.0, hi=1.0, lo_open=True)
    t.finish()
    if grow and adaptive and source == "own":
        raise CaseError('[model] grow = true: needs zone_aggregates = "whole" (the particles '
                        'the zone grows into are the whole specimen\'s); or set grow = false')
    return ModelConfig(adaptive, threshold, continuum, source, grow,
                       None if first == threshold else first)
