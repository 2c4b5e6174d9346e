"""Crash-safe files: every output is written to a temporary file beside it and renamed over
it (atomic on POSIX), so a reader, a resumed study or a kill -9 never meets half a file."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from ..errors import CaseError


@contextmanager
def replacing(path: str | Path):
    """Yield a temporary path beside ``path``; renamed over it when the block succeeds,
    removed when it fails. The temporary name keeps the suffix (writers infer the format)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:      # a full disk, a file-size limit: the error names the file
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: str | Path, text: str) -> None:
    with replacing(path) as tmp:
        tmp.write_text(text)


def write_bytes(path: str | Path, data: bytes) -> None:
    """``data`` into ``path`` atomically, its folder created."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        tmp.write_bytes(data)


def finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN or Infinity)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def json_text(data: dict) -> str:
    """What write_json writes: None for NaN and infinities (strict JSON parsers reject them)."""
    return json.dumps(finite(data), indent=2, allow_nan=False) + "\n"


def write_json(path: str | Path, data: dict) -> None:
    """JSON (json_text), atomically."""
    write_text(path, json_text(data))


def write_with(path: str | Path, writer: Callable[[Path], None]) -> None:
    """``writer(tmp)`` writes the file (meshio, matplotlib, numpy); renamed over ``path``."""
    with replacing(path) as tmp:
        writer(tmp)


def read_json(path: str | Path) -> dict | None:
    """A JSON file, or None when it is missing or unreadable (a damaged file is as good as
    none: the run that made it is run again)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def output_dir(path: str | Path) -> Path:
    """The output directory, created; a path that is a file, lies under a file or cannot be
    written is a one-line CaseError (it names the path)."""
    path = Path(path)
    for p in [path, *path.parents]:
        if p.exists() and not p.is_dir():
            raise CaseError(f"{path}: output path {'is' if p == path else 'lies under'} a "
                            f"file ({p}), not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(f"{path}: cannot create the output directory ({exc.strerror})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise CaseError(f"{path}: output directory is not writable")
    return path


class BackgroundWrites:
    """Files written on one worker thread while the run goes on (a ParaView frame spends
    most of its time in zlib, which releases the GIL: a paper specimen's ~100 frame pairs
    took 2.9 s of its 19 s run in the main thread). ``submit`` queues a call, at most
    ``depth`` pending (then it waits for the oldest); ``wait`` returns once every queued
    write is on disk and raises the first one's error, if any; ``close`` waits and ends the
    thread."""

    def __init__(self, depth: int = 4):
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ldpm-writes")
        self._pending: list = []
        self._depth = depth

    def submit(self, fn: Callable, *args) -> None:
        self._pending.append(self._pool.submit(fn, *args))
        while len(self._pending) > self._depth:
            self._pending.pop(0).result()

    def wait(self) -> None:
        pending, self._pending = self._pending, []
        for fut in pending:
            fut.result()

    def close(self) -> None:
        try:
            self.wait()
        finally:
            self._pool.shutdown(wait=True)
