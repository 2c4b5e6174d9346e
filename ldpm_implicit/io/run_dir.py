"""A run's output directory: what it holds, whether it may be written, and the files a run
streams into it (curve.csv row by row, summary.json from the start, a checkpoint).

One writer at a time: a run holds an advisory lock on its folder (``FolderLock``) for its
life, and a second one is refused at once. A run never silently replaces another run's
results: into a folder that holds any run's files (whatever its summary.json says, or
whether it exists) it refuses unless told to overwrite (the old series are cleared first) or
to resume (from the checkpoint, if it is of the same inputs). Particles and lattices are
reused only when the hash of the inputs that made them matches (config.Case.inputs_hash)."""

from __future__ import annotations

import fcntl
import os
import pickle
import shutil
import warnings
from pathlib import Path

from ..errors import CaseError, LdpmWarning
from .curves import CURVE_COLUMNS, curve_text, format_row
from .files import json_text, output_dir, read_json, write_json, write_text, write_with

CHECKPOINT = "checkpoint.pkl"
# what a run writes (beside the generation's particles.csv, mesostructure.png/.vtu)
RUN_FILES = ("summary.json", "curve.csv", "curve.json", "curve.png", "cracks.png", "cracks.npz",
             "facets.pvd", "cells.pvd", "displacements.vtu",
             CHECKPOINT)
CHECKPOINT_VERSION = 3    # 3: solvers/path.py's records, the loop's Peak
# what each kind of checkpoint must hold (a foreign or damaged pickle is refused by name)
CHECKPOINT_KEYS = {"finished": {"summary", "rows"},
                   "running": {"loop", "loop_step", "rows", "book"}}
LOCK_FILE = ".ldpm.lock"


class FolderLock:
    """An advisory lock (flock) on a folder, held from ``acquire`` to ``release`` (or the
    process's end, however it ends): a second writer into the folder is refused at once with
    a one-line error naming the holder, never left to interleave its files with the first's."""

    def __init__(self, path: Path, what: str):
        self.path, self.what, self._fh = Path(path), what, None

    def acquire(self) -> FolderLock:
        fh = open(self.path / LOCK_FILE, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if not isinstance(exc, BlockingIOError):     # a file system without locks
                warnings.warn(f"{self.path}: cannot be locked ({exc.strerror}); nothing "
                              "stops a second run from writing into it", LdpmWarning,
                              stacklevel=2)
                self._fh = fh
                return self
            fh.seek(0)
            holder = fh.read().strip() or "another ldpm process"
            fh.close()
            raise CaseError(f"{self.path}: {holder} is writing into this folder; wait for it "
                            "to end or choose another output folder") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"ldpm {self.what} (pid {os.getpid()})\n")
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        if self._fh is not None:
            self._fh.close()         # closing the file drops the lock
            self._fh = None

    def __enter__(self) -> FolderLock:
        return self if self._fh is not None else self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def run_files_in(path: Path) -> list[str]:
    """The files of a run that ``path`` holds: a summary.json counts when it is a run's or
    unreadable (a generation's is not a run's), particles.csv when no generation summary
    says which inputs made it."""
    found = [n for n in RUN_FILES if n != "summary.json" and (path / n).exists()]
    if (path / "series").is_dir():
        found.append("series/")
    summary = read_json(path / "summary.json")
    if (path / "summary.json").exists() and (summary is None or "law" in summary):
        found.insert(0, "summary.json")
    if (path / "particles.csv").exists() and "particles" not in ((summary or {}).get(
            "inputs") or {}):
        found.append("particles.csv")
    return found


def claim_folder(path: Path, overwrite: bool, what: str, whole_run: bool = False
                 ) -> FolderLock:
    """A folder for a writer other than a run (generate, tessellate, Result.save): locked
    and refused when it holds a run's files (``whole_run``, for a copy of a whole run: a
    generation's too), unless ``overwrite`` (then they are cleared). Returns the lock (a
    context manager)."""
    lock = FolderLock(path, what).acquire()
    found = run_files_in(path)
    if whole_run:
        found += [n for n in ("summary.json", "particles.csv")
                  if (path / n).exists() and n not in found]
    if found and not overwrite:
        lock.release()
        raise CaseError(f"{path}: holds a run's files ({', '.join(found)}); --overwrite "
                        "(overwrite=True) replaces them")
    if found:
        clear_run_files(path)
        (path / "particles.csv").unlink(missing_ok=True)
    return lock


class RunDir:
    """The directory of one ``ldpm run``, locked for the run's life (``close`` releases it);
    ``mode``: "new", "overwrite" or "resume"."""

    def __init__(self, path: str | Path, run_hash: str, mode: str = "new", rank: int = 0,
                 near: dict[str, str] | None = None):
        self.path = output_dir(path)
        self.run_hash = run_hash
        # the hashes of the same case under settings that move no number, each with what it
        # set ([output]): a --resume across one says so instead of "the case changed"
        self.near = near or {}
        self.checkpoint = None
        self.lock = None
        if rank != 0:            # MPI: rank 0 alone checks, clears and writes
            return
        self.lock = FolderLock(self.path, "run").acquire()
        try:
            self._open(mode)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self.lock is not None:
            self.lock.release()

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _open(self, mode: str) -> None:
        old = read_json(self.path / "summary.json") or {}
        if mode == "resume" and not (self.path / CHECKPOINT).exists():
            # stopped before its first checkpoint: the same run starts again from step 0
            found = (old.get("inputs") or {}).get("run")
            if "law" in old and found != self.run_hash:
                raise CaseError(f"{self.path}: --resume: holds a run of other inputs"
                                f"{self._near(found)} and no checkpoint; --overwrite starts "
                                "afresh")
            self.clear()
        elif mode == "resume":
            self.checkpoint = self._read_checkpoint()
        else:
            if "law" in old and mode != "overwrite":
                raise CaseError(f"{self.path}: holds the results of a run ({old.get('case')!r},"
                                f" status {old.get('status', 'finished')}); --overwrite "
                                "replaces them, --resume continues a stopped run")
            found = run_files_in(self.path)
            if found and mode != "overwrite":
                raise CaseError(f"{self.path}: holds a run's files ({', '.join(found)}) "
                                "without a readable summary of them; --overwrite replaces "
                                "them, --resume continues from its checkpoint")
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
        keys = CHECKPOINT_KEYS.get(data.get("status")) if isinstance(data, dict) else None
        if keys is None or not keys <= data.keys():
            raise CaseError(f"{f}: --resume: not a checkpoint of ldpm (damaged or foreign); "
                            "--overwrite starts afresh")
        if data.get("version") != CHECKPOINT_VERSION:
            raise CaseError(f"{f}: --resume: a checkpoint of another version of ldpm")
        if data.get("inputs") != self.run_hash:
            said = self._near(data.get("inputs")) or " (the case changed since it was written)"
            raise CaseError(f"{f}: --resume: the checkpoint is of other inputs{said}; "
                            "--overwrite starts afresh")
        return data

    def _near(self, found) -> str:
        """What the run found had set, where its hash is one of ``near``'s."""
        if found not in self.near:
            return ""
        return (f" (its run had {self.near[found]}: the files a run writes are among its "
                "inputs; set them so to resume it)")

    def save_checkpoint(self, data: dict) -> None:
        """Pickled atomically: a kill during the write leaves the previous checkpoint."""
        data = {**data, "version": CHECKPOINT_VERSION, "inputs": self.run_hash}

        def dump(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                pickle.dump(data, fh, protocol=pickle.HIGHEST_PROTOCOL)

        write_with(self.path / CHECKPOINT, dump)

    def write_summary(self, summary: dict) -> None:
        write_json(self.path / "summary.json", summary)

    def restore_finished(self, columns: tuple[str, ...]) -> list[str]:
        """A finished run resumed: curve.csv and summary.json checked against the checkpoint
        (their exact text) and rewritten from it when missing or damaged; returns the names
        of the files rewritten."""
        ck = self.checkpoint
        texts = {"curve.csv": curve_text(ck["rows"], columns),
                 "summary.json": json_text(ck["summary"])}
        rewritten = damaged_outputs(self.path, ck, columns)
        for name in rewritten:
            write_text(self.path / name, texts[name])
        return rewritten


def damaged_outputs(path: Path, ck: dict | None = None,
                    columns: tuple[str, ...] | None = None) -> list[str]:
    """Which of a finished run's curve.csv and summary.json differ from its checkpoint (a
    row missing or changed, a file deleted or cut; the header too when ``columns`` are
    given); [] when whole or when ``path`` has no readable finished checkpoint (``ck``: the
    checkpoint, when already read)."""
    if ck is None:
        try:
            with open(path / CHECKPOINT, "rb") as fh:
                ck = pickle.load(fh)
        except Exception:            # none, or damaged: nothing to check against
            return []
        if not (isinstance(ck, dict) and ck.get("status") == "finished"
                and CHECKPOINT_KEYS["finished"] <= ck.keys()):
            return []
    want_head, _, want_body = curve_text(ck["rows"], columns or ()).partition("\n")
    damaged = []
    try:
        head, _, body = (path / "curve.csv").read_text().partition("\n")
        if body != want_body or (columns is not None and head != want_head):
            damaged.append("curve.csv")
    except (OSError, UnicodeDecodeError):
        damaged.append("curve.csv")
    try:
        if (path / "summary.json").read_text() != json_text(ck["summary"]):
            damaged.append("summary.json")
    except (OSError, UnicodeDecodeError):
        damaged.append("summary.json")
    return damaged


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
        self._named(self._write, curve_text(self.rows, columns))   # meanings: curve.json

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
