"""A study: several aggregate families x seeds, run in parallel processes, resumable.

The study file names the families (each a case file ``<cases>/<prefix><family>.toml``), the
seeds, and the sections that override every family's case (``[overrides]``, e.g. loading and
solver). Each specimen runs in DIR/<family>/seed_<k>/ exactly as ``ldpm run`` would; a specimen
whose summary.json exists is not run again unless its case changed (the old summary is kept
as summary.previous.json). Then DIR gets study.csv, mean_curves.png,
mesostructures.png and failure_patterns.png.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .api import read_table, run
from .config import Case
from .errors import CaseError
from .io.files import output_dir, read_json, write_bytes, write_json, write_text
from .io.progress import Progress
from .io.run_dir import CHECKPOINT, LOCK_FILE, FolderLock, clear_run_files, damaged_outputs
from .io.study_outputs import is_done, read_curve_safe, write_study_outputs
from .study_engine import RETRIES, WorkerDied, run_jobs, stop_asked
from .tomltable import Table, load_toml


@dataclass(frozen=True)
class Study:
    name: str
    families: tuple[str, ...]
    seeds: tuple[int, ...]
    case_dir: Path
    prefix: str
    overrides: dict
    processes: int


def read_study(path: str | Path) -> Study:
    path = Path(path)
    t = Table(load_toml(path, "study file"), "")
    name = t.get("name", str, path.stem)
    families = t.get("families", list)
    seeds = t.get("seeds", list)
    if not families or not all(isinstance(f, str) for f in families):
        raise CaseError("families: must be a non-empty array of family names")
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                            for s in seeds):
        raise CaseError("seeds: must be a non-empty array of integers >= 0")
    for what, values in (("seeds", seeds), ("families", families)):
        dup = sorted({v for v in values if values.count(v) > 1})
        if dup:
            raise CaseError(f"{what}: {', '.join(map(str, dup))} given twice (each specimen "
                            "has one folder)")
    case_dir = path.parent / t.get("case_dir", str, ".")
    prefix = t.get("prefix", str, "")
    for fam in families:
        if not (case_dir / f"{prefix}{fam}.toml").exists():
            known = sorted(p.stem[len(prefix):] for p in case_dir.glob(f"{prefix}*.toml"))
            raise CaseError(f"families: unknown family {fam!r} (no {prefix}{fam}.toml in "
                            f"{case_dir}; known: {', '.join(known)})")
    overrides = t.get("overrides", dict, {})
    processes = t.integer("processes", 0, lo=0, hi=256)
    t.finish()
    if "loading" not in overrides:
        raise CaseError("[overrides.loading]: required section missing (kind)")
    return Study(name, tuple(families), tuple(seeds), case_dir, prefix, overrides,
                 processes or os.cpu_count() or 1)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def dump_toml(data: dict, prefix: str = "") -> str:
    """A small TOML writer for nested tables of scalars and arrays (case files)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{prefix}.{k}" if prefix else k
            body = dump_toml(v, name)
            lines.append(f"\n[{name}]\n{body}" if body.strip() else f"\n[{name}]")
    return "\n".join(lines)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out.get(k, {}), v) if isinstance(v, dict) else v
    return out


def specimen_cases(study: Study, out: Path) -> list[tuple[str, int, Path]]:
    """Write each specimen's case file; returns (family, seed, directory)."""
    jobs = []
    for fam in study.families:
        base = load_toml(study.case_dir / f"{study.prefix}{fam}.toml")
        for seed in study.seeds:
            d = out / fam / f"seed_{seed}"
            d.mkdir(parents=True, exist_ok=True)
            data = _merge(base, study.overrides)
            data["seed"] = seed
            data["name"] = f"{fam}_seed{seed}"
            try:                 # every specimen's case valid before any runs
                Case.from_dict(data)
            except CaseError as exc:
                raise CaseError(f"{study.case_dir / (study.prefix + fam + '.toml')} with the "
                                f"study's overrides: {exc}") from None
            text = dump_toml(data) + "\n"
            case, summary = d / "case.toml", d / "summary.json"
            if summary.exists() and case.exists() and case.read_text() != text:
                # the case changed since that run: run it again, keeping the old summary
                summary.replace(d / "summary.previous.json")
            write_text(case, text)
            jobs.append((fam, seed, d))
    return jobs


def _run_in(d: Path) -> tuple[str, dict, bool]:
    """The specimen of folder ``d``, isolated: any failure is its result, never the study's
    end. Returns its status line, summary, and whether it resumed (else its folder's earlier
    run files were replaced)."""
    resumed = False
    try:
        case = Case.load(d / "case.toml")
        # a specimen stopped or killed mid-run continues from its checkpoint
        # (or a finished one whose outputs were damaged: rewritten from its checkpoint)
        resumed = (d / CHECKPOINT).exists() and (read_json(d / "summary.json") or {}
                                                 ).get("status") != "failed"
        try:
            res = run(case, d, resume=resumed, overwrite=not resumed)
        except CaseError:
            if not resumed:
                raise
            resumed = False
            res = run(case, d, overwrite=True)        # a checkpoint of other inputs
        s = res.summary
        status = "ok" if s.get("status") == "finished" else \
            f"{s.get('status')}: {s.get('stop_reason')}"
    except Exception as exc:       # a failure of one specimen is recorded, not raised
        if stop_asked():
            raise KeyboardInterrupt from exc     # the study's stop, not the specimen's failure
        status = f"failed: {type(exc).__name__}: {exc}"
        s = _mark_failed(d, status)
    return status, s, resumed


def _run_one(job) -> tuple[str, int, str, dict]:
    """One specimen in a local worker, in its own folder of the study."""
    fam, seed, d = job
    t0 = time.perf_counter()
    status, s, _ = _run_in(d)
    return fam, seed, status, {**s, "wall_time_s": time.perf_counter() - t0}


def _files(d: Path, series: bool) -> dict[str, bytes]:
    """A specimen folder's files by relative path (its lock aside; ``series``: with the
    ParaView series)."""
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != LOCK_FILE
            and (series or p.relative_to(d).parts[0] != "series")}


@dataclass
class _Shipped:
    """What a cluster's worker sends back for a specimen: ``_run_one``'s result, every file
    the run left in its folder, and whether it resumed the folder's earlier run."""

    result: tuple[str, int, str, dict]
    files: dict[str, bytes]
    resumed: bool


def _run_shipped(job) -> _Shipped:
    """One specimen on a cluster's worker, which need not see the study's folder: its files
    (the series aside: a run never reads them) come in the job, it runs in a temporary
    folder there, and every file it made goes back to the client with its result."""
    fam, seed, files = job
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ldpm_specimen_") as tmp:
        d = Path(tmp)
        for rel, data in files.items():
            write_bytes(d / rel, data)
        status, s, resumed = _run_in(d)
        made = _files(d, series=True)
    return _Shipped((fam, seed, status, {**s, "wall_time_s": time.perf_counter() - t0}),
                    made, resumed)


def _write_back(d: Path, files: dict[str, bytes], resumed: bool) -> None:
    """A shipped specimen's files into its folder of the study: an earlier run's files
    removed first unless the specimen resumed it."""
    with FolderLock(d, "specimen"):
        if not resumed:
            clear_run_files(d)
        for rel, data in files.items():
            write_bytes(d / rel, data)


def run_study(path: str | Path, out: str | Path, progress: bool = False,
              scheduler: str | None = None, scheduler_file: str | None = None) -> dict:
    """Run (or resume) the study; returns {"ran": n, "skipped": n, "failed": [...]}, where
    ``failed`` lists every specimen whose summary says failed, of this run or an earlier one.
    A specimen is done when its summary says it finished (or failed with a reason); a
    damaged, partial or interrupted one is run again. A specimen whose worker dies is run
    again once, then marked failed (study_engine.py). With ``scheduler`` (tcp://HOST:PORT)
    or ``scheduler_file``, the specimens run on that Dask cluster (dask_engine.py) and this
    process writes every file."""
    study = read_study(path)
    if scheduler is not None and scheduler_file is not None:
        raise CaseError("--scheduler and --scheduler-file: give one of them")
    out = output_dir(out)
    with FolderLock(out, "study"):      # one study per folder (its specimens are locked too)
        client = None
        if scheduler is not None or scheduler_file is not None:
            from .dask_engine import connect
            client = connect(scheduler, scheduler_file)
        try:
            return _run_study(study, out, progress, client)
        finally:
            if client is not None:
                client.close()


def _run_study(study: Study, out: Path, progress: bool, client) -> dict:
    jobs = specimen_cases(study, out)
    todo = [j for j in jobs if not _done(j[2])]
    where = "" if client is None else f" on {client.scheduler.address}"
    bar = Progress(f"study {study.name}{where}", total=len(todo), unit="specimen",
                   enabled=progress)
    folder = {(fam, seed): d for fam, seed, d in jobs}

    def report(job, result) -> None:
        fam, seed = job[0], job[1]
        if isinstance(result, WorkerDied):
            status = f"failed: {result}" if client else f"failed: {result}, {RETRIES + 1} times"
            result = fam, seed, status, _mark_failed(folder[fam, seed], status)
        elif isinstance(result, _Shipped):
            _write_back(folder[fam, seed], result.files, result.resumed)
            result = result.result
        fam, seed, status, s = result
        peak = s.get("peak_stress")
        bar.line(f"{fam} seed {seed}: {status}; peak "
                 f"{'-' if peak is None else f'{peak:.2f} MPa'}, reached 20 %: "
                 f"{'yes' if s.get('reached_20pct_post_peak') else 'no'}, "
                 f"{s.get('wall_time_s', 0.0):.0f} s")
        bar.update()

    def on_retry(job, reason: str) -> None:
        bar.line(f"{job[0]} seed {job[1]}: {reason}" + ("" if client else "; running it again"))

    def stopped(job):
        return job[0], job[1], "interrupted: the study stopped (resumable)", {}

    try:
        if todo and client is None:
            run_jobs(_run_one, todo, study.processes, report, on_retry, stopped)
        elif todo:
            from .dask_engine import run_jobs_dask
            shipped = [(fam, seed, _files(d, series=False)) for fam, seed, d in todo]
            run_jobs_dask(_run_shipped, shipped, client, report, on_retry, stopped)
    finally:
        # Ctrl-C or SIGTERM too: each running specimen stopped at its next step with a
        # checkpoint (resumed by the next `ldpm study`), the queued ones not started
        bar.close()
        write_study_outputs(study, out, jobs)
    failed = []
    for fam, seed, d in jobs:
        s = read_json(d / "summary.json") or {}
        if s.get("status") == "failed":
            failed.append(f"{fam} seed {seed}: {s.get('stop_reason', 'failed')}")
    return {"ran": len(todo), "skipped": len(jobs) - len(todo), "failed": failed}


def _mark_failed(d: Path, reason: str) -> dict:
    """A specimen's summary marked failed with ``reason`` (what it said before is kept)."""
    s = {**(read_json(d / "summary.json") or {}), "status": "failed", "complete": False,
         "stop_reason": reason}
    write_json(d / "summary.json", s)
    return s


def _done(d: Path) -> bool:
    """Done and whole: a finished specimen's curve.csv and summary.json are those of its
    checkpoint (a curve cut short is not accepted)."""
    s = read_json(d / "summary.json")
    if not is_done(s, read_curve_safe(d / "curve.csv")):
        return False
    return s.get("status") != "finished" or not damaged_outputs(d)


@dataclass
class StudyResult:
    """``ran``/``skipped``: specimens run now / found done; ``failed``: 'family seed k:
    reason' lines; ``table``: study.csv as columns; ``directory``: the study's folder."""

    ran: int
    skipped: int
    failed: list[str]
    table: dict[str, np.ndarray]
    directory: Path


def study(path: str | Path, out: str | Path, progress: bool = False, *,
          scheduler: str | None = None, scheduler_file: str | None = None) -> StudyResult:
    """Families x seeds of a study file in parallel processes (resumable), with study.csv,
    specimens.csv and the figures in ``out``; on a running Dask cluster with ``scheduler``
    ("tcp://HOST:PORT") or ``scheduler_file`` (its workers need not see ``out``)."""
    res = run_study(path, out, progress, scheduler, scheduler_file)
    table = read_table(Path(out) / "study.csv")
    return StudyResult(res["ran"], res["skipped"], res["failed"], table, Path(out))
