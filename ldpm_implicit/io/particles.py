"""particles.csv: one row per particle, ``id,x,y,a,b,m,angle`` (mm, radians)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CaseError
from ..geometry.placement import Mesostructure
from .files import write_with

HEADER = "id,x,y,a,b,m,angle"


def write_particles(path: str | Path, meso: Mesostructure) -> None:
    """a <= b are the unenlarged semi-axes; angle is the major axis from +x."""
    data = np.column_stack([np.arange(meso.n), meso.x, meso.y, meso.a, meso.b, meso.m,
                            meso.angle])
    write_with(path, lambda t: np.savetxt(t, data, delimiter=",", header=HEADER,
                                          comments="", fmt=["%d"] + ["%.17g"] * 6))


def read_particles(path: str | Path, width: float, height: float,
                   shape: str = "rectangle") -> Mesostructure:
    """Read particles.csv back (enlarged axes are not stored; they equal the unenlarged ones);
    ``shape``: the specimen's (rectangle, disk)."""
    path = Path(path)
    with open(path) as fh:
        if fh.readline().strip() != HEADER:
            raise CaseError(f"{path}: expected header {HEADER!r}")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    _, x, y, a, b, m, angle = data.T
    return Mesostructure(width, height, x, y, a, b, m, angle, np.zeros(len(x), int), a, b,
                         shape=shape)
