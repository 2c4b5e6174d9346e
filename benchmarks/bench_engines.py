"""The study engines against each other on one study (default: `make run`'s quick preset, six
specimens): the local pool with 1 and with 2 worker processes, and a Dask LocalCluster of 2
worker processes (its start and close included), each into a fresh folder, in one process one
after the other. Prints a row per engine (wall time, its ratio to the local pool of 2) and
whether each study.csv equals the local pool's byte for byte.
Run: .venv/bin/python benchmarks/bench_engines.py [study file]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ldpm_implicit.studies import dump_toml, study  # noqa: E402
from ldpm_implicit.tomltable import load_toml  # noqa: E402


def _with_processes(path: Path, n: int, where: Path) -> Path:
    data = load_toml(path)
    data["processes"] = n
    data["case_dir"] = str((path.parent / data.get("case_dir", ".")).resolve())
    out = where / f"processes_{n}.toml"
    out.write_text(dump_toml(data) + "\n")
    return out


def main() -> None:
    path = Path(sys.argv[1] if len(sys.argv) > 1 else ROOT / "cases/paper_compression_quick.toml")
    from distributed import LocalCluster

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_engines_") as tmp:
        tmp = Path(tmp)
        for name, n, dask in (("local pool, 2 processes", 2, False),
                              ("local pool, 1 process", 1, False),
                              ("Dask LocalCluster, 2 workers", 2, True)):
            spec, out = _with_processes(path, n, tmp), tmp / name.replace(" ", "_")
            t0 = time.perf_counter()
            if dask:
                with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
                    res = study(spec, out, scheduler=cluster.scheduler_address)
            else:
                res = study(spec, out)
            wall = time.perf_counter() - t0
            rows.append((name, wall, res.ran, len(res.failed), (out / "study.csv").read_bytes()))
            print(f"{name}: {wall:.1f} s", flush=True)
    ref = rows[0]
    print(f"\n{path.name}, {ref[2]} specimens")
    print("| engine | wall (s) | / local pool of 2 | failed | study.csv as the local pool's |")
    print("|---|---|---|---|---|")
    for name, wall, _, failed, table in rows:
        print(f"| {name} | {wall:.1f} | {wall / ref[1]:.2f} | {failed} | "
              f"{'same' if table == ref[4] else 'DIFFERS'} |")


if __name__ == "__main__":
    main()
