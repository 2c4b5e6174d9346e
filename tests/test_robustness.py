"""Runs that survive interruption and never lie (issue 14): each test holds one defect that
main had (streaming, resume, input keys, verified solves, exit codes, one-line errors)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import SMALL_TOML, kill_when

from ldpm_implicit.cli import main

LDPM = [sys.executable, "-m", "ldpm_implicit.cli"]
SMALL = """seed = 3
[specimen]
width = {width}
height = 40.0
[aggregates]
d_min = 4.0
d_max = 8.0
fraction = 0.36
[loading]
kind = "tension"
platens = "bonded"
"""
IMPLEX = (SMALL_TOML.replace("seed = 3", "seed = 1").replace("fraction = 0.36",
                                                             "fraction = 0.4")
          + '[solver]\nscheme = "implex"\ncontrol = "indirect"\n')


def _case(tmp_path: Path, text: str = SMALL.format(width=30.0), name="case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _strict_json(path: Path) -> dict:
    """summary.json as a strict parser reads it (NaN and Infinity are not JSON)."""
    def bad(c):
        raise ValueError(f"non-JSON constant {c}")
    return json.loads(path.read_text(), parse_constant=bad)


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("text,rows", [(SMALL.format(width=30.0), 12), (IMPLEX, 120)],
                         ids=["newton", "implex"])
def test_kill9_then_resume_gives_the_uninterrupted_curve(tmp_path, text, rows):
    case = _case(tmp_path, text)
    assert main(["run", str(case), "-o", str(tmp_path / "a"), "-q"]) == 0
    b = tmp_path / "b"
    code = kill_when(LDPM + ["run", str(case), "-o", str(b), "-q", "--checkpoint-every", "7"],
                      b / "curve.csv", rows, signal.SIGKILL)
    assert code == -signal.SIGKILL
    # what kill -9 left is readable: the summary says running, the curve has its rows
    assert _strict_json(b / "summary.json")["status"] == "running"
    assert (b / "curve.csv").read_text().count("\n") >= rows + 3
    assert main(["run", str(case), "-o", str(b), "-q", "--resume"]) == 0
    assert (b / "curve.csv").read_bytes() == (tmp_path / "a" / "curve.csv").read_bytes()
    sa, sb = (_strict_json(d / "summary.json") for d in (tmp_path / "a", b))
    assert sb["resumed_from_step"] > 0 and sb["status"] == "finished"
    for k in ("peak_stress", "steps", "energy_residual", "stop_reason"):
        assert sa[k] == sb[k]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_at_a_step_with_outputs_and_exit_4(tmp_path, sig):
    case = _case(tmp_path, IMPLEX)
    out = tmp_path / "o"
    code = kill_when(LDPM + ["run", str(case), "-o", str(out), "-q"], out / "curve.csv", 15,
                      sig)
    assert code == 4
    s = _strict_json(out / "summary.json")
    assert s["status"] == "interrupted" and s["complete"] is False
    lines = [ln for ln in (out / "curve.csv").read_text().splitlines()
             if ln and not ln.startswith("#")]
    assert len(lines) - 2 == s["steps"] >= 15       # header, step 0, then every step
    assert (out / "checkpoint.pkl").exists() and (out / "cracks.png").exists()


def test_particles_are_reused_only_for_the_same_inputs(tmp_path):
    assert main(["generate", str(_case(tmp_path, SMALL.format(width=30.0), "a.toml")),
                 "-o", str(tmp_path / "o"), "-q"]) == 0
    n30 = _strict_json(tmp_path / "o" / "summary.json")["n_particles"]
    wide = _case(tmp_path, SMALL.format(width=45.0), "b.toml")
    assert main(["run", str(wide), "-o", str(tmp_path / "o"), "-q"]) == 0
    s = _strict_json(tmp_path / "o" / "summary.json")
    assert s["particles_source"] == "generated" and s["n_particles"] > 1.3 * n30


def test_a_run_folder_is_not_overwritten_silently(tmp_path, capsys):
    case = _case(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(case), "-o", str(out), "-q"]) == 0
    series = sorted((out / "series").iterdir())
    (out / "series" / "step_99999_facets.vtu").write_text("old")
    assert main(["run", str(case), "-o", str(out), "-q"]) == 2
    assert "--overwrite" in _one_line_error(capsys)
    assert main(["generate", str(case), "-o", str(out), "-q"]) == 2
    _one_line_error(capsys)
    assert main(["run", str(case), "-o", str(out), "-q", "--overwrite"]) == 0
    assert sorted((out / "series").iterdir()) == series      # the old series cleared


def test_an_inaccurate_linear_solve_is_a_failure(tmp_path, capsys):
    text = SMALL.format(width=30.0).replace(
        'kind = "tension"\nplatens = "bonded"',
        'kind = "compression"\nplatens = "frictionless"\ndisplacement = 0.01') + (
        '[material]\nlaw = "elastic"\n[solver.petsc_options]\npc_type = "jacobi"\n')
    assert main(["run", str(_case(tmp_path, text)), "-o", str(tmp_path / "o"), "-q"]) == 3
    err = capsys.readouterr().err
    assert "inaccurate" in err and "jacobi" in err


@pytest.mark.parametrize("opts,cli", [({"ksp_typo": "cg"}, ""), ({"ksp_type": "nosuch"}, ""),
                                      ({"pc_type": "banana"}, ""), ({}, "garbage words"),
                                      ({}, "-ksp_type cg"), ({}, "-ldpm_pc_typo lu")])
def test_unknown_petsc_options_are_input_errors(tmp_path, capsys, opts, cli):
    text = SMALL.format(width=30.0) + "[solver.petsc_options]\n" + "".join(
        f'{k} = "{v}"\n' for k, v in opts.items())
    args = ["run", str(_case(tmp_path, text)), "-o", str(tmp_path / "o"), "-q"]
    assert main(args + (["--petsc-options", cli] if cli else [])) == 2
    _one_line_error(capsys)


def test_a_run_that_stops_before_its_target_exits_3_with_its_steps(tmp_path, capsys):
    text = SMALL.format(width=30.0) + "[solver]\nmax_steps = 4\n"
    out = tmp_path / "o"
    assert main(["run", str(_case(tmp_path, text)), "-o", str(out), "-q"]) == 3
    s = _strict_json(out / "summary.json")
    assert s["status"] == "failed" and s["steps"] == 4 and not s["complete"]
    assert "run failed" in capsys.readouterr().err


@pytest.mark.parametrize("what", ["folder_as_case", "output_is_file", "output_under_file",
                                  "not_utf8", "too_few_particles", "huge_specimen",
                                  "tiny_spacing", "max_tries"])
def test_one_line_for_each_bad_input(tmp_path, capsys, what):
    case = _case(tmp_path)
    out = tmp_path / "o"
    if what == "folder_as_case":
        case = tmp_path
    elif what == "output_is_file":
        out.write_text("x")
    elif what == "output_under_file":
        out.write_text("x")
        out = out / "sub"
    elif what == "not_utf8":
        case.write_bytes(b"seed = 1\n\xff\xfe = 2\n")
    elif what == "too_few_particles":
        case.write_text(SMALL.format(width=30.0).replace("d_min = 4.0\nd_max = 8.0\n"
                                                         "fraction = 0.36",
                                                         "d_min = 8.0\nd_max = 9.0\n"
                                                         "fraction = 0.1"))
    elif what == "huge_specimen":
        case.write_text(SMALL.format(width=1e5).replace("height = 40.0", "height = 1e5"))
    elif what == "tiny_spacing":
        case.write_text(SMALL.format(width=30.0) + "[tessellation]\nspacing = 0.001\n")
    elif what == "max_tries":
        case.write_text(SMALL.format(width=30.0).replace("fraction = 0.36",
                                                         "fraction = 0.36\nmax_tries = 100000000"))
    t0 = time.monotonic()
    assert main(["run", str(case), "-o", str(out), "-q"]) == 2
    assert time.monotonic() - t0 < 30
    err = _one_line_error(capsys)
    if what == "too_few_particles":
        assert "too few particles" in err


def test_study_isolates_a_failing_specimen(tmp_path, capsys):
    fam = SMALL.format(width=30.0).split("[loading]")[0]
    (tmp_path / "fam_a.toml").write_text(fam)
    (tmp_path / "fam_b.toml").write_text(fam + '[solver.petsc_options]\nksp_typo = "cg"\n')
    (tmp_path / "s.toml").write_text('families = ["a", "b"]\nseeds = [1]\nprefix = "fam_"\n'
                                     'processes = 2\n[overrides.loading]\nkind = "tension"\n'
                                     'platens = "bonded"\n')
    out = tmp_path / "out"
    assert main(["study", str(tmp_path / "s.toml"), "-o", str(out), "-q"]) == 3
    assert "1 failed" in capsys.readouterr().out
    # a family with no finished specimen keeps its row; every row as wide as its header
    with open(out / "study.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [(r["family"], r["specimens"], r["failed"]) for r in table] == [
        ("a", "1", "0"), ("b", "0", "1")]
    assert table[1]["peak_stress_mean"] == "nan"
    with open(out / "specimens.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert {len(r) for r in rows} == {len(rows[0])}
    b = dict(zip(rows[0], rows[2]))
    assert (b["family"], b["status"]) == ("b", "failed") and "ksp_typo" in b["reason"]
    # a damaged summary of a finished specimen: rerun on resume, no crash; the failed
    # specimen of the first run is still reported (not rerun: its failure is its input's)
    (out / "a" / "seed_1" / "summary.json").write_text('{"stop_re')
    assert main(["study", str(tmp_path / "s.toml"), "-o", str(out), "-q"]) == 3
    assert "1 specimens run, 1 already done, 1 failed" in capsys.readouterr().out


def test_duplicate_seeds_are_an_input_error(tmp_path, capsys):
    (tmp_path / "fam_a.toml").write_text(SMALL.format(width=30.0))
    (tmp_path / "s.toml").write_text('families = ["a"]\nseeds = [1, 1]\nprefix = "fam_"\n'
                                     '[overrides.loading]\nkind = "tension"\n')
    assert main(["study", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o")]) == 2
    assert "given twice" in _one_line_error(capsys)


def test_a_nonlinear_run_on_two_mpi_ranks_agrees_with_one(tmp_path):
    import shutil

    import numpy as np

    from ldpm_implicit.io.curves import read_curve

    if shutil.which("mpiexec") is None:
        pytest.skip("mpiexec not installed")
    case = _case(tmp_path)
    assert main(["run", str(case), "-o", str(tmp_path / "one"), "-q"]) == 0
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    r = subprocess.run(["mpiexec", "-n", "2", *LDPM, "run", str(case), "-o",
                        str(tmp_path / "two"), "-q"], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("status finished") == 1          # rank 0 speaks for the run
    one, two = (read_curve(tmp_path / d / "curve.csv") for d in ("one", "two"))
    assert len(one["step"]) == len(two["step"]) > 20
    for k in ("axial_stress", "axial_strain", "lateral_strain", "dissipated_energy"):
        scale = np.abs(one[k]).max()
        assert np.abs(one[k] - two[k]).max() <= 1e-8 * scale, k
    s = _strict_json(tmp_path / "two" / "summary.json")
    assert s["status"] == "finished" and s["n_facets"] > 0
    assert not list((tmp_path / "two").glob(".*tmp*"))      # no half-written files left


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        f = task / "children"
        if f.exists():
            out += [int(x) for x in f.read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"      # a zombie has exited


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_study_workers_die_with_the_parent(tmp_path):
    (tmp_path / "fam_a.toml").write_text(IMPLEX.split("[loading]")[0])
    (tmp_path / "s.toml").write_text('families = ["a"]\nseeds = [1, 2]\nprefix = "fam_"\n'
                                     'processes = 2\n[overrides.loading]\n'
                                     'kind = "compression"\n[overrides.solver]\n'
                                     'scheme = "implex"\ncontrol = "indirect"\n')
    p = subprocess.Popen(LDPM + ["study", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o"),
                                 "-q"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    curve = tmp_path / "o" / "a" / "seed_1" / "curve.csv"
    while not curve.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    workers = [c for c in _children(p.pid) if _alive(c)]
    assert workers, "no worker started"
    p.kill()
    p.wait()
    t1 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t1 < 3:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)


def test_bad_petsc_values_and_bad_families_are_one_line(tmp_path, capsys):
    text = SMALL.format(width=30.0) + '[solver.petsc_options]\nksp_type = "cg"\n' \
        'ksp_rtol = "abc"\n'
    assert main(["run", str(_case(tmp_path, text)), "-o", str(tmp_path / "o"), "-q"]) == 2
    _one_line_error(capsys)
    (tmp_path / "fam_a.toml").write_text(SMALL.format(width=-3.0).split("[loading]")[0])
    (tmp_path / "s.toml").write_text('families = ["a"]\nseeds = [1]\nprefix = "fam_"\n'
                                     '[overrides.loading]\nkind = "tension"\n')
    assert main(["study", str(tmp_path / "s.toml"), "-o", str(tmp_path / "s")]) == 2
    assert "fam_a.toml" in _one_line_error(capsys)


def test_resume_before_the_first_checkpoint_starts_again(tmp_path):
    case = _case(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(case), "-o", str(out), "-q", "--resume"]) == 0
    assert _strict_json(out / "summary.json")["status"] == "finished"


def test_the_lateral_strain_is_a_target(tmp_path):
    from ldpm_implicit.io.curves import read_curve

    text = IMPLEX + "max_lateral_strain = 0.0015\n"
    out = tmp_path / "o"
    assert main(["run", str(_case(tmp_path, text)), "-o", str(out), "-q"]) == 0
    s = _strict_json(out / "summary.json")
    assert "maximum lateral strain" in s["stop_reason"] and s["complete"]
    lat = read_curve(out / "curve.csv")["lateral_strain"]
    assert lat[-1] >= 0.0015 > lat[-2]


def test_a_curve_cut_mid_row_reads_up_to_the_last_whole_step(tmp_path):
    from ldpm_implicit.io.curves import read_curve

    assert main(["run", str(_case(tmp_path)), "-o", str(tmp_path / "o"), "-q"]) == 0
    text = (tmp_path / "o" / "curve.csv").read_text()
    whole = read_curve(tmp_path / "o" / "curve.csv")
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - 5])              # a kill in the last row's write
    c = read_curve(cut)
    assert len(c["step"]) == len(whole["step"]) - 1
    assert (c["axial_stress"] == whole["axial_stress"][:-1]).all()


def _ended(summary: Path) -> bool:
    try:
        return json.loads(summary.read_text()).get("status") not in (None, "running")
    except (OSError, ValueError):       # not written yet, or caught mid-write
        return False


def _stopped(d: Path) -> bool:
    """The run in ``d`` stopped with a checkpoint, or (a busy machine: its stop took longer
    than the engine's grace, e.g. flushing ParaView frames; seen with three test processes
    on two cores) was killed after its last checkpoint."""
    status = _strict_json(d / "summary.json")["status"]
    return status == "interrupted" or (status == "running" and (d / "checkpoint.pkl").exists())


def _interrupted_study(tmp_path, families: dict[str, str], seeds: str, rows: int,
                       ended: str | None = None):
    """A two-process IMPL-EX compression study of ``families`` (name: extra case text) and
    ``seeds``, sent SIGTERM once family a's seed 1 has ``rows`` curve rows (and family
    ``ended``'s seed 1 has ended, when given): (study file, output directory, exit
    code)."""
    base = IMPLEX.split("[loading]")[0]
    for name, extra in families.items():
        (tmp_path / f"fam_{name}.toml").write_text(base + extra)
    study = tmp_path / "s.toml"
    study.write_text(f'families = {list(families)}\nseeds = {seeds}\nprefix = "fam_"\n'
                     'processes = 2\n[overrides.loading]\nkind = "compression"\n'
                     '[overrides.solver]\nscheme = "implex"\ncontrol = "indirect"\n'
                     .replace("'", '"'))
    out = tmp_path / "o"
    done = None if ended is None else out / ended / "seed_1" / "summary.json"
    code = kill_when(LDPM + ["study", str(study), "-o", str(out), "-q"],
                      out / "a" / "seed_1" / "curve.csv", rows, signal.SIGTERM,
                      also=None if done is None else lambda: _ended(done))
    return study, out, code


def test_an_interrupted_study_stops_its_specimens_and_resumes_them(tmp_path, capsys):
    study, out, code = _interrupted_study(tmp_path, {"a": ""}, "[1, 2]", 40)
    assert code == 4
    for seed in (1, 2):
        d = out / "a" / f"seed_{seed}"
        assert _stopped(d) or _strict_json(d / "summary.json")["status"] == "finished"
    assert main(["study", str(study), "-o", str(out), "-q"]) == 0
    s = _strict_json(out / "a" / "seed_1" / "summary.json")
    assert s["status"] == "finished" and s["resumed_from_step"] >= 40


def test_a_study_interrupted_with_an_idle_worker_stops(tmp_path):
    """SIGTERM to a study one of whose two workers has finished its specimen and waits for
    another: the study stops the other specimen with a checkpoint and exits (its idle worker
    was once killed by its own watcher while waiting for a task, holding the pool's queue
    lock, and the study's Pool.terminate then hung for ever)."""
    # a runs on past 20 % post-peak: waiting for b, the signal once came after a's end
    _, out, code = _interrupted_study(
        tmp_path, {"a": "[solver]\nstop_post_peak = 0.0\n", "b": "[solver]\nmax_steps = 1\n"},
        "[1]", 120, ended="b")
    assert code == 4
    # b had ended at its step cap before the signal (its worker idle; the test waits for
    # it: while every worker but the first was deaf to its stop, b ran on through it)
    assert _strict_json(out / "b" / "seed_1" / "summary.json")["steps"] == 1
    assert _stopped(out / "a" / "seed_1")


def test_resuming_a_stopped_run_with_nothing_left_keeps_its_outputs(tmp_path):
    """A run at its step cap resumed: no step is left, the end is drawn from the saved
    state (the stop's checkpoint once held the end's crack openings instead: a crash)."""
    text = SMALL.format(width=30.0) + "[solver]\nmax_steps = 4\n"
    case, out = _case(tmp_path, text), tmp_path / "o"
    assert main(["run", str(case), "-o", str(out), "-q"]) == 3
    curve = (out / "curve.csv").read_bytes()
    assert main(["run", str(case), "-o", str(out), "-q", "--resume"]) == 3
    assert (out / "curve.csv").read_bytes() == curve
    assert _strict_json(out / "summary.json")["steps"] == 4


def test_background_writes_are_on_disk_after_wait_and_say_their_errors(tmp_path):
    """The ParaView frames are written on a worker thread: after ``wait`` every queued file
    is whole on disk, and a write that failed raises there (never lost silently)."""
    from ldpm_implicit.io.files import BackgroundWrites, write_text

    writes = BackgroundWrites(depth=2)
    for k in range(20):
        writes.submit(write_text, tmp_path / f"frame_{k}.txt", str(k) * 100_000)
    writes.wait()
    assert all((tmp_path / f"frame_{k}.txt").read_text() == str(k) * 100_000
               for k in range(20))
    writes.submit(write_text, tmp_path / "no_such_dir" / "frame.txt", "x")
    with pytest.raises(OSError):
        writes.wait()
    writes.close()
