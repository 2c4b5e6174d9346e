"""The case file's ``[output]``: which of a run's files beyond its numbers are written."""

from __future__ import annotations

from dataclasses import dataclass

from ..tomltable import Table


@dataclass(frozen=True)
class Output:
    """figures: the PNGs (mesostructure.png, curve.png, cracks.png, zone.png); fields: the
    ParaView files (mesostructure.vtu, the series of facet and cell fields with their .pvd
    files, an elastic run's displacements.vtu). Off, a run still writes its numbers
    (summary.json, curve.csv/.json, particles.csv, cracks.npz and its checkpoint): what a
    sweep or a fit reads. Neither moves a number of the run."""

    figures: bool = True
    fields: bool = True

    @property
    def default(self) -> bool:
        return self == Output()


# a case's [output] table that writes a run's numbers only (a sweep's, a fit's)
NUMBERS_ONLY = {"figures": False, "fields": False}


def parse_output(t: Table) -> Output:
    out = Output(t.get("figures", bool, True), t.get("fields", bool, True))
    t.finish()
    return out
