"""A run's output directory: what it holds, whether it may be written, and the files a run
streams into it (curve.csv row by row, summary.json from the start, a checkpoint).

A run never silently replaces another run's results: into a folder that holds them it
refuses unless told to overwrite (the old series are cleared first) or to resume (from the
checkpoint, if it is of the same inputs). Particles and lattices are reused only when the
hash of the inputs that made them matches (config.Case.inputs_hash)."""

from __future__ import annotations

import pickle
import shutil
from pathlib import Path

from ..errors import CaseError
from .curves import CURVE_COLUMNS, format_row
from .files import output_dir, read_json, write_json, write_with

CHECKPOINT = "checkpoint.pkl"
# what a run writes (beside the generation's particles.csv, mesostructure.png/.vtu)
RUN_FILES = ("summary.json", "curve.csv", "curve.json", "curve.png", "cracks.png", "cracks.npz",
             "facets.pvd", "cells.pvd", "displacements.vtu",
             CHECKPOINT)
CHECKPOINT_VERSION = 3    # 3: solvers/path.py's records, the loop's Peak


class RunDir:
    """The directory of one ``ldpm run``; ``mode``: "new", "overwrite" or "resume"."""

    def __init__(self, path: str | Path, run_hash: str, mode: str = "new", rank: int = 0):
        self.path = output_dir(path)
        self.run_hash = run_hash
        self.checkpoint = None
        if rank != 0:            # MPI: rank 0 alone checks, clears and writes
            return
        old = read_json(self.path / "summary.json") or {}
        if mode == "resume" and not (self.path / CHECKPOINT).exists():
            # stopped before its first checkpoint: the same run starts again from step 0
            if "law" in old and (old.get("inputs") or {}).get("run") != run_hash:
                raise CaseError(f"{self.path}: --resume: holds a run of other inputs and no "
                                "checkpoint; --overwrite starts afresh")
            self.clear()
        elif mode == "resume":
            self.checkpoint = self._read_checkpoint()
        else:
            if "law" in old and mode != "overwrite":
                raise CaseError(f"{self.path}: holds the results of a run ({old.get('case')!r},"
                                f" status {old.get('status', 'finished')}); --overwrite "
                                "replaces them, --resume continues a stopped run")
            if mode == "overwrite":
                self.clear()

    def clear(self) -> None:
        clear_run_files(self.path)

    def _read_checkpoint(self) -> dict:
        f = self.path / CHECKPOINT
        try:
            with open(f, "rb") as fh:
                data = pickle.load(fh)
        except Exception as exc:   # a damaged file: one line, not the unpickler's traceback
            raise CaseError(f"{f}: --resume: the checkpoint cannot be read ({exc})") from None
        if data.get("version") != CHECKPOINT_VERSION:
            raise CaseError(f"{f}: --resume: a checkpoint of another version of ldpm")
        if data.get("inputs") != self.run_hash:
            raise CaseError(f"{f}: --resume: the checkpoint is of other inputs (the case "
                            "changed since it was written); --overwrite starts afresh")
        return data

    def save_checkpoint(self, data: dict) -> None:
        """Pickled atomically: a kill during the write leaves the previous checkpoint."""
        data = {**data, "version": CHECKPOINT_VERSION, "inputs": self.run_hash}

        def dump(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                pickle.dump(data, fh, protocol=pickle.HIGHEST_PROTOCOL)

        write_with(self.path / CHECKPOINT, dump)

    def write_summary(self, summary: dict) -> None:
        write_json(self.path / "summary.json", summary)


def clear_run_files(path: Path) -> None:
    """Remove a previous run's files and series (not the generation's particles)."""
    for name in RUN_FILES:
        (path / name).unlink(missing_ok=True)
    shutil.rmtree(path / "series", ignore_errors=True)


def cached_summary(path: Path, stage: str, wanted: str) -> dict | None:
    """The summary of ``path`` if its ``inputs[stage]`` hash is ``wanted`` (else None)."""
    s = read_json(path / "summary.json")
    if s is not None and (s.get("inputs") or {}).get(stage) == wanted:
        return s
    return None


class CurveWriter:
    """curve.csv, one row appended and flushed per accepted step: a kill at any moment
    leaves every row up to the last step (a partial last line is dropped on resume)."""

    def __init__(self, path: Path, rows: list[tuple] = (),
                 columns: tuple[str, ...] = CURVE_COLUMNS):
        self.path = path
        self.rows = list(rows)
        self._fh = self._named(open, path, "w")
        text = ",".join(columns) + "\n" + "".join(format_row(r) for r in self.rows)
        self._named(self._write, text)      # plain CSV: meanings in curve.json

    def append(self, row: tuple) -> None:
        self.rows.append(row)
        self._named(self._write, format_row(row))

    def _write(self, text: str) -> None:
        self._fh.write(text)
        self._fh.flush()

    def _named(self, fn, *args):
        """``fn(*args)``; an OSError (a full disk, a file-size limit) names curve.csv."""
        try:
            return fn(*args)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
