"""The ``ldpm`` command, a thin layer over the API (api.py). Exit codes (README): 0 complete,
2 the user's input (one line), 3 a numerical failure (the steps so far kept), 4 stopped or
interrupted (resumable with ``--resume``)."""

from __future__ import annotations

import _thread
import signal
import sys
import threading
import time
import warnings


def _stop_while_loading(signum, frame):
    """SIGINT/SIGTERM while the command's own modules load (before main): exit 4 at once,
    not a traceback from an import."""
    print("ldpm: interrupted", file=sys.stderr)
    raise SystemExit(4)


# only as the program itself (``ldpm``, ``python -m ldpm_implicit.cli``), never when imported
# by another program, and not in a study's worker (it starts with the signals ignored)
if (__name__ == "__main__" or sys.argv[0].rsplit("/", 1)[-1] == "ldpm") and (
        signal.getsignal(signal.SIGINT) is signal.default_int_handler):
    for _s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_s, _stop_while_loading)

import argparse  # noqa: E402  (after the handlers: a signal from the first instruction on)
import math  # noqa: E402
import shlex  # noqa: E402
from pathlib import Path  # noqa: E402

# light on purpose: main() takes SIGTERM before numpy and PETSc are loaded (by the commands)
from .errors import CaseError, LdpmWarning, OptionsError, SolverError, StopSignal  # noqa: E402


def _summary_line(case_name: str, summary: dict, out: Path) -> str:
    if summary.get("law") == "elastic":
        return (f"{case_name}: E_apparent = {summary['E_apparent']:.0f} MPa, nu_apparent = "
                f"{summary['nu_apparent']:.3f}, {summary['n_dofs']} DOFs, {summary['solver']}"
                f" -> {out}")
    exact = ""
    if summary.get("energy_residual") is not None:
        mob = summary.get("max_out_of_balance")
        exact = (f"; out of balance <= {mob:.2%}" if mob is not None else "") + (
            f", {summary['jump_steps']} marked jumps, energy residual "
            f"{summary['energy_residual']:+.2%}")
    peak = summary.get("peak_stress")
    where = (f"peak {peak:.2f} MPa at strain {summary['strain_at_peak']:.2e}"
             if peak is not None else "no step converged")
    if summary.get("nominal_strength") is not None:
        where = (f"peak load {summary['peak_load']:.1f} N/mm (sigma_N "
                 f"{summary['nominal_strength']:.2f} MPa), work of fracture "
                 f"{summary['work_of_fracture']:.4f} N/mm")
    elif summary.get("splitting_strength") is not None:
        where = (f"peak load {summary['peak_load']:.1f} N/mm (f_st "
                 f"{summary['splitting_strength']:.2f} MPa)")
    return (f"{case_name}: {where}, {summary['steps']} steps, {summary.get('iterations', 0)} "
            f"iterations, {summary['wall_time_s']:.1f} s; {summary['stop_reason']}{exact}; "
            f"status {summary['status']} -> {out}")


def _insert_petsc_options(text: str) -> list[str]:
    """``--petsc-options`` into PETSc's database; returns the names inserted (removed again
    when the command ends). Each word must be an option (-name) or the value after one."""
    from petsc4py import PETSc

    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise CaseError(f"--petsc-options: cannot be parsed ({exc})") from None
    names, prev_option = [], False
    for w in words:
        if w.startswith("-") and len(w) > 1 and not _is_number(w):
            names.append(w.lstrip("-"))
            prev_option = True
        elif prev_option:
            prev_option = False
        else:
            raise CaseError(f"--petsc-options: {w!r} is neither an option (-name) nor the "
                            "value of one")
    for n in names:
        if not n.startswith("ldpm_"):
            raise CaseError(f"--petsc-options: -{n}: ldpm's solver options take the prefix "
                            f"-ldpm_ (e.g. -ldpm_{n})")
    PETSc.Options().insertString(text)
    return names


def _is_number(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def _case(path: str, sets: list[str] | None = None):
    from .config import Case

    return Case.load(path, parse_sets(sets or []))


def parse_sets(sets: list[str]) -> dict:
    """``--set key=value`` pairs as overrides; the value is read as TOML (40.0, "indirect",
    true, [1, 2]), or taken as a string when it is not TOML."""
    from .tomltable import tomllib

    out = {}
    for item in sets:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise CaseError(f"--set {item!r}: expected key=value, e.g. specimen.width=40.0")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out[key.strip()] = value
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from .api import run

    if args.resume and args.overwrite:
        raise CaseError("--resume and --overwrite: give one of them")
    inserted = _insert_petsc_options(args.petsc_options) if args.petsc_options else []
    try:
        case = _case(args.case, args.set)
        if args.checkpoint_every < 1:
            raise CaseError("--checkpoint-every: must be an integer >= 1 (steps)")
        res = run(case, args.output, progress=not args.quiet, resume=args.resume,
                  overwrite=args.overwrite, allow_large=args.allow_large,
                  checkpoint_every=args.checkpoint_every)
    finally:
        if inserted:
            from petsc4py import PETSc

            for n in inserted:
                PETSc.Options().delValue(n)
    s = res.summary
    from .pipeline import mpi_rank

    if mpi_rank() != 0:          # MPI: rank 0 speaks for the run
        return res.exit_code
    if s.get("status") == "failed":
        print(f"ldpm: run failed: {s.get('stop_reason')} (the steps so far are in "
              f"{args.output})", file=sys.stderr)
    elif s.get("status") in ("interrupted", "stopped"):
        print(f"ldpm: {s.get('stop_reason')}; ldpm run {args.case} -o {args.output} "
              "--resume continues it", file=sys.stderr)
    if not args.quiet or s.get("status") == "finished":
        print(_summary_line(case.name, s, Path(args.output)))
    return res.exit_code


def cmd_tessellate(args: argparse.Namespace) -> int:
    from .io.files import output_dir
    from .io.run_dir import claim_folder

    case = _case(args.case, args.set)
    out = output_dir(args.output)
    with claim_folder(out, args.overwrite, "tessellate"):
        return _tessellate(args, case, out)


def _tessellate(args: argparse.Namespace, case, out: Path) -> int:
    from . import pipeline
    from .io.files import write_json
    from .io.lattice_io import write_cells_vtu, write_facets_csv, write_facets_vtu
    from .io.plots import save_tessellation

    meso, gen = pipeline.mesostructure(case, out, not args.quiet, args.allow_large)
    lattice = pipeline.tessellate(case, meso, allow_large=args.allow_large)
    write_facets_csv(out / "facets.csv", lattice)
    write_cells_vtu(out / "cells.vtu", lattice)
    write_facets_vtu(out / "facets.vtu", lattice)
    summary = {**gen, "inputs": {**gen.get("inputs", {}),
                                 "lattice": case.inputs_hash("lattice")}}
    summary["tessellation"] = pipeline.tessellation_summary(lattice, meso)
    lattices, titles = [lattice], [f"{lattice.method} cells"]
    if args.compare:
        other = pipeline.tessellate(case, meso, "classic" if lattice.method == "grid"
                                    else "grid")
        summary["compare"] = pipeline.tessellation_summary(other, meso)
        lattices, titles = [other, lattice], [f"{other.method} cells", f"{lattice.method} cells"]
    save_tessellation(out / "tessellation.png", meso, lattices, titles)
    write_json(out / "summary.json", summary)
    t = summary["tessellation"]
    print(f"{case.name}: {t['method']} h = {t['spacing_mm']} mm, {t['n_facets']} facets, "
          f"containment min {t['containment_min']:.4f}, {t['wall_time_s']:.2f} s -> {out}")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    from . import pipeline
    from .io.files import output_dir
    from .io.run_dir import claim_folder

    out = Path(args.output)
    results = []
    for path in args.cases:
        case = _case(path, args.set)
        target = output_dir(out if len(args.cases) == 1 else out / Path(path).stem)
        with claim_folder(target, args.overwrite, "generate"):
            meso, s = pipeline.generate(case, target, not args.quiet, args.allow_large)
        print(f"{case.name}: {s['n_particles']} particles, fraction "
              f"{s['fraction_actual']:.4f} (target {s['fraction_target']:.4f}), "
              f"placement {s['wall_time_s']['placement_s']:.2f} s -> {target}")
        results.append((case, meso))
    if len(results) > 1:
        from .io.plots import save_mesostructure_grid

        save_mesostructure_grid(out / "mesostructures.png", [m for _, m in results],
                                [c.name for c, _ in results])
    return 0


def cmd_facet_path(args: argparse.Namespace) -> int:
    import numpy as np

    from .mechanics.facet_path import drive, read_path, write_output
    from .mechanics.params import FacetParams, read_params

    params = read_params(args.params) if args.params else FacetParams()
    if not (args.length > 0 and math.isfinite(args.length)):
        raise CaseError(f"--length = {args.length}: must be a finite strut length > 0 (mm)")
    with np.errstate(all="ignore"):     # a non-finite result is refused below, by name
        out = drive(params, args.length, read_path(args.path))
    bad = [k for k, v in out.items() if not np.isfinite(v).all()]
    if bad:
        k = int(np.argmin(np.isfinite(out[bad[0]])))
        raise SolverError(f"{args.path}: step {k + 1}: {', '.join(bad)} not finite (strains "
                          "beyond what the law can evaluate); nothing written")
    from .io.files import output_dir

    output_dir(Path(args.output).parent)
    write_output(args.output, out)
    print(f"{len(out['sigma_N'])} steps -> {args.output}")
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from .studies import study

    res = study(args.study, args.output, progress=not args.quiet,
                scheduler=args.scheduler, scheduler_file=args.scheduler_file)
    print(f"study: {res.ran} specimens run, {res.skipped} already done, "
          f"{len(res.failed)} failed -> {args.output}")
    return 0 if not res.failed else 3


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibration import calibrate

    rep = calibrate(args.file, args.output, progress=not args.quiet)
    print("calibrate: " + ", ".join(f"{k} = {v:.4g}" for k, v in rep["parameters"].items())
          + f" ({rep['rounds']} rounds, {rep['runs_total']} runs) -> "
          f"{Path(args.output) / 'material.toml'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ldpm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate and place the aggregates of case files")
    g.add_argument("cases", nargs="+", help="case file(s) (TOML)")
    g.add_argument("-o", "--output", required=True, help="output directory")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _common(g)
    g.set_defaults(func=cmd_generate)
    t = sub.add_parser("tessellate", help="cells and facets of a case (generates if needed)")
    t.add_argument("case", help="case file (TOML)")
    t.add_argument("-o", "--output", required=True, help="output directory")
    t.add_argument("--compare", action="store_true",
                   help="also the other method (classic vs grid), side by side")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _common(t)
    t.set_defaults(func=cmd_tessellate)
    r = sub.add_parser("run", help="load a specimen (generates and tessellates as needed)")
    r.add_argument("case", help="case file (TOML) with a [loading] section")
    r.add_argument("-o", "--output", required=True, help="output directory")
    r.add_argument("--petsc-options", default="",
                   help='PETSc options, e.g. "-ldpm_ksp_type cg -ldpm_pc_type gamg"')
    r.add_argument("-q", "--quiet", action="store_true", help="no progress")
    r.add_argument("--resume", action="store_true",
                   help="continue a stopped or interrupted run from its checkpoint")
    r.add_argument("--checkpoint-every", type=int, default=200, metavar="N",
                   help="steps between checkpoints (one is also written at every stop)")
    _common(r)
    r.set_defaults(func=cmd_run)
    st = sub.add_parser("study", help="families x seeds in parallel processes (resumable)")
    st.add_argument("study", help="study file (TOML)")
    st.add_argument("-o", "--output", required=True, help="output directory")
    st.add_argument("-q", "--quiet", action="store_true", help="no progress")
    where = st.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run the specimens on this Dask scheduler's workers (default: "
                            "this machine's cores)")
    where.add_argument("--scheduler-file", metavar="FILE",
                       help="the Dask scheduler named in this file (dask-scheduler "
                            "--scheduler-file FILE)")
    st.set_defaults(func=cmd_study)
    c = sub.add_parser("calibrate", help="fit the facet parameters to measured properties, "
                                         "each measured by a scene's case file")
    c.add_argument("file", help="calibration file (TOML: [targets], [scenes])")
    c.add_argument("-o", "--output", required=True, help="output directory")
    c.add_argument("-q", "--quiet", action="store_true", help="no progress")
    c.set_defaults(func=cmd_calibrate)
    f = sub.add_parser("facet-path", help="drive one facet along a total-strain path")
    f.add_argument("--params", help="parameter file ([material] table; default: Table 1)")
    f.add_argument("--path", required=True, help="CSV with header eps_N,eps_T,eps_V")
    f.add_argument("--length", type=float, required=True, help="strut length l_ij (mm)")
    f.add_argument("-o", "--output", required=True, help="output CSV")
    f.set_defaults(func=cmd_facet_path)
    return parser


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a case-file value, e.g. --set specimen.width=40.0 "
                        "(repeatable; checked as the file is)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of a run in the output directory")
    p.add_argument("--allow-large", action="store_true",
                   help="lift the bounds on particles and grid points (pipeline.py)")


_signals_taken: list[int] = []
_stop_again = threading.Event()      # a stop swallowed where it was raised: raise the next


def _stop(signum, frame):
    """SIGTERM and SIGINT outside a load path (a run's loop installs its own handlers and
    stops at the next step boundary): as Ctrl-C, and noted, because an import that the
    signal interrupts may turn it into another error (numpy raises ImportError). Only the
    first is raised: a second (OpenMPI's singleton orted forwards the process group's
    SIGTERM) would break into the stop's own clean-up on its way to main, or escape main
    and end the process with a traceback instead of exit 4; so a second Ctrl-C does not cut
    a study's grace for its workers (study_engine.GRACE_S) short."""
    _signals_taken.append(signum)
    if len(_signals_taken) == 1 or _stop_again.is_set():
        _stop_again.clear()
        raise StopSignal


def _stop_swallowed(hook):
    """sys.unraisablehook that gives a stop the code could not raise another try: raised in
    a callback (a weakref's, during an import), it would be printed as "Exception ignored"
    and the command would go on to the end. The signal is sent again, to the main thread,
    by another thread a moment later: sent from here (os.kill, raise_signal) it would be
    taken at once, inside this hook, and be swallowed again."""
    def again(unraisable):
        if not isinstance(unraisable.exc_value, StopSignal):
            hook(unraisable)
            return
        _stop_again.set()
        _thread.start_new_thread(_send_later,
                                 (threading.main_thread().ident, _signals_taken[0]))
    return again


def _send_later(thread_id: int, signum: int) -> None:
    time.sleep(0.05)         # past the hook's last instruction: there the signal is lost
    signal.pthread_kill(thread_id, signum)


def main(argv: list[str] | None = None, exiting: bool = False) -> int:
    """``ldpm ARGS``: the exit code (README). ``exiting``: the process ends right after (the
    console entry): a signal after a stop is then ignored, not a traceback at exit (MPI's
    singleton launcher forwards the batch system's SIGTERM as a second signal)."""
    main_thread = threading.current_thread() is threading.main_thread()
    _signals_taken.clear()
    _stop_again.clear()
    previous = ({s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
                if main_thread else {})
    show, unraisable = warnings.showwarning, sys.unraisablehook
    warnings.showwarning = _warning_line(show)
    if main_thread:
        sys.unraisablehook = _stop_swallowed(unraisable)
    try:
        return _command(build_parser().parse_args(argv))
    except BaseException as exc:     # from the first instruction on, also while importing
        if not (isinstance(exc, KeyboardInterrupt) or _signals_taken):
            raise
        print("ldpm: interrupted", file=sys.stderr)
        return 4
    finally:
        warnings.showwarning, sys.unraisablehook = show, unraisable
        for s, h in previous.items():
            if exiting and _signals_taken:
                h = signal.SIG_IGN
            elif h is _stop_while_loading:      # the module's own: Python's again
                h = signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL
            signal.signal(s, h)


def _warning_line(show):
    """ldpm's notes (LdpmWarning) as one line on stderr; other warnings as Python shows them."""
    def line(message, category, filename, lineno, file=None, text=None):
        if issubclass(category, LdpmWarning):
            print(f"ldpm: warning: {message}", file=sys.stderr)
        else:
            show(message, category, filename, lineno, file, text)
    return line


def entry() -> int:
    """The ``ldpm`` console command."""
    return main(exiting=True)


def _command(args: argparse.Namespace) -> int:
    """The command, its errors turned into one line and the exit code (README)."""
    try:
        return args.func(args)
    except (CaseError, OptionsError) as exc:
        print(f"ldpm: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"ldpm: solver error: {exc}", file=sys.stderr)
        return 3
    except MemoryError:
        print("ldpm: error: out of memory (a smaller specimen or a coarser spacing)",
              file=sys.stderr)
        return 2
    except OSError as exc:     # a full disk, a file vanished under the run
        print(f"ldpm: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
