"""The ``ldpm`` command. A user's mistake (CaseError) prints one line and exits with 2."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .errors import CaseError


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n")


def generate_case(case_path: Path, out: Path, progress: bool = True) -> dict:
    """``ldpm generate`` for one case: particles.csv, summary.json, mesostructure.png/.vtu."""
    from .config import read_case
    from .geometry import generate_mesostructure
    from .io.particles import write_particles
    from .io.plots import save_mesostructure
    from .io.vtk import write_mesostructure_vtu

    case = read_case(case_path)
    meso, times = generate_mesostructure(case, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    write_particles(out / "particles.csv", meso)
    save_mesostructure(out / "mesostructure.png", meso, case.name)
    write_mesostructure_vtu(out / "mesostructure.vtu", meso)
    times["output_s"] = time.perf_counter() - t0
    sieves = meso.sieves
    summary = {
        "case": case.name,
        "seed": case.seed,
        "n_particles": meso.n,
        "fraction_target": case.aggregates.fraction,
        "fraction_actual": meso.fraction,
        "grading_2d": "mass fractions passing taken as area fractions of the section",
        "intervals": [
            {"d_lo_mm": float(sieves[k]), "d_hi_mm": float(sieves[k + 1]),
             "area_target_mm2": float(meso.target_area[k]),
             "area_actual_mm2": float(meso.interval_area()[k]),
             "n_particles": int((meso.interval == k).sum())}
            for k in range(len(sieves) - 1)],
        "wall_time_s": times,
    }
    _write_json(out / "summary.json", summary)
    return {"case": case, "meso": meso, "summary": summary}


def cmd_generate(args: argparse.Namespace) -> int:
    out = Path(args.output)
    results = []
    for path in args.cases:
        target = out if len(args.cases) == 1 else out / Path(path).stem
        res = generate_case(Path(path), target, progress=not args.quiet)
        s = res["summary"]
        print(f"{res['case'].name}: {s['n_particles']} particles, fraction "
              f"{s['fraction_actual']:.4f} (target {s['fraction_target']:.4f}), "
              f"placement {s['wall_time_s']['placement_s']:.2f} s -> {target}")
        results.append(res)
    if len(results) > 1:
        from .io.plots import save_mesostructure_grid

        save_mesostructure_grid(out / "mesostructures.png", [r["meso"] for r in results],
                                [r["case"].name for r in results])
    return 0


def cmd_facet_path(args: argparse.Namespace) -> int:
    from .mechanics.facet_path import drive, read_path, write_output
    from .mechanics.params import FacetParams, read_params

    params = read_params(args.params) if args.params else FacetParams()
    out = drive(params, args.length, read_path(args.path))
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    write_output(args.output, out)
    print(f"{len(out['sigma_N'])} steps -> {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ldpm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate and place the aggregates of case files")
    g.add_argument("cases", nargs="+", help="case file(s) (TOML)")
    g.add_argument("-o", "--output", required=True, help="output directory")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=cmd_generate)
    f = sub.add_parser("facet-path", help="drive one facet along a total-strain path")
    f.add_argument("--params", help="parameter file ([material] table; default: Table 1)")
    f.add_argument("--path", required=True, help="CSV with header eps_N,eps_T,eps_V")
    f.add_argument("--length", type=float, required=True, help="strut length l_ij (mm)")
    f.add_argument("-o", "--output", required=True, help="output CSV")
    f.set_defaults(func=cmd_facet_path)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CaseError as exc:
        print(f"ldpm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
