"""The public API of one run: what ``ldpm`` is built on (docs/api.md); a study's is in
studies.py (``study``, ``StudyResult``), which builds on this module.

    from ldpm_implicit import Case, run
    case = Case.load("cases/paper_circles.toml", {"specimen.width": 40.0})
    result = run(case)                       # nothing printed unless progress=True
    result.curve["axial_stress"], result.summary["peak_stress"]
    result.save("out/circles")               # the files ``ldpm run`` writes
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import pipeline
from .config import Case
from .geometry.placement import Mesostructure
from .io.curves import read_curve
from .tessellation.lattice import Lattice


@dataclass
class Result:
    """A run's outputs. ``curve``: curve.csv's columns as arrays (``control`` as strings;
    empty for an elastic run); ``summary``: the dict written as summary.json; ``directory``:
    where the run wrote its files (a temporary one when ``run`` had no ``out``)."""

    case: Case
    summary: dict
    curve: dict[str, np.ndarray]
    directory: Path
    mesostructure: Mesostructure | None = None
    lattice: Lattice | None = None
    _tmp: tempfile.TemporaryDirectory | None = field(default=None, repr=False)

    @property
    def exit_code(self) -> int:
        """What ``ldpm run`` exits with for this result (README, "Exit codes")."""
        return pipeline.EXIT_CODES.get(self.summary.get("status", "finished"), 3)

    def save(self, directory: str | Path, overwrite: bool = False) -> Path:
        """Write the files ``ldpm run`` writes into ``directory`` (created). A folder that
        holds another run's or a generation's files is refused unless ``overwrite`` (they
        are cleared first)."""
        from .io.files import output_dir
        from .io.run_dir import LOCK_FILE, claim_folder

        directory = output_dir(directory)
        if directory.resolve() != self.directory.resolve():
            with claim_folder(directory, overwrite, "save", whole_run=True):
                shutil.copytree(self.directory, directory, dirs_exist_ok=True,
                                ignore=shutil.ignore_patterns(LOCK_FILE))
        return directory


def generate(case: Case, out: str | Path | None = None, progress: bool = False,
             allow_large: bool = False) -> Mesostructure:
    """Stages 1-2: the case's aggregates, generated and placed (with ``out``: particles.csv,
    mesostructure.png/.vtu and summary.json written there)."""
    from .io.files import output_dir

    return pipeline.generate(case, output_dir(out) if out is not None else None, progress,
                             allow_large)[0]


def tessellate(case: Case, meso: Mesostructure | None = None, method: str | None = None,
               allow_large: bool = False) -> Lattice:
    """Stage 3: cells and facets (the case's method, or ``method``: "grid" | "classic")."""
    if meso is None:
        meso = generate(case, allow_large=allow_large)
    return pipeline.tessellate(case, meso, method, allow_large)


def run(case: Case, out: str | Path | None = None, progress: bool = False, *,
        resume: bool = False, overwrite: bool = False, allow_large: bool = False,
        checkpoint_every: int = pipeline.CHECKPOINT_EVERY) -> Result:
    """Generate, tessellate and load ``case``, as ``ldpm run`` does. Into ``out`` when given
    (a folder holding another run's results is refused unless ``overwrite``; ``resume``
    continues from its checkpoint), else into a temporary folder (``Result.save`` copies
    it). A numerical failure or a stop is reported in ``summary["status"]``, not raised."""
    from .errors import CaseError

    if not isinstance(case, Case):
        raise CaseError(f"case: expected an ldpm_implicit.Case (Case.load, Case.from_dict), "
                        f"got {type(case).__name__}")
    for name, flag in (("resume", resume), ("overwrite", overwrite), ("progress", progress)):
        if not isinstance(flag, bool):
            raise CaseError(f"{name}: expected True or False, got {flag!r}")
    if resume and overwrite:
        raise CaseError("resume and overwrite: give one of them")
    if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int) \
            or checkpoint_every < 1:
        raise CaseError(f"checkpoint_every = {checkpoint_every!r}: must be an integer >= 1 "
                        "(steps between two checkpoints)")
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="ldpm_run_")
        out = tmp.name
    mode = "resume" if resume else "overwrite" if overwrite else "new"
    summary, meso, lattice, _ = pipeline.run_case(case, Path(out), progress, mode,
                                                  allow_large, checkpoint_every)
    curve_csv = Path(out) / "curve.csv"
    # the numbers of the file itself, so that a script and ``ldpm run`` agree exactly
    curve = read_curve(curve_csv) if curve_csv.exists() else {}
    return Result(case, summary, curve, Path(out), meso, lattice, tmp)


def read_table(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        return {}
    lines = path.read_text().splitlines()
    names = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:] if ln]
    out = {}
    for j, name in enumerate(names):
        col = [r[j] for r in rows]
        try:
            out[name] = np.array(col, dtype=float)
        except ValueError:
            out[name] = np.array(col)
    return out


__all__ = ["Case", "Result", "generate", "read_table", "run", "tessellate"]
