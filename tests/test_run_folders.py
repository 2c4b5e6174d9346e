"""One run per folder, and a finished run that verifies itself (issue 35): the lock, the
refusal of a folder holding any run's files, a damaged finished run repaired on --resume,
a damaged or foreign checkpoint as one line, Result.save that does not mix runs."""

from __future__ import annotations

import json
import pickle
import subprocess
import time

import pytest
from support import SMALL_TOML, run_text
from test_robustness import LDPM, SMALL

from ldpm_implicit import Case
from ldpm_implicit.cli import main
from ldpm_implicit.errors import CaseError, LdpmWarning
from ldpm_implicit.io.run_dir import CHECKPOINT, FolderLock

TENSION = SMALL.format(width=30.0)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


def test_a_second_run_into_a_locked_folder_is_refused_at_once(tmp_path):
    (tmp_path / "case.toml").write_text(TENSION)
    out = tmp_path / "o"
    out.mkdir()
    with FolderLock(out, "run"):
        t0 = time.monotonic()
        with pytest.raises(CaseError, match="ldpm run .pid .* is writing into this folder"):
            run_text(TENSION, tmp_path)
        assert time.monotonic() - t0 < 1.0
    assert not (out / "curve.csv").exists()
    assert run_text(TENSION, tmp_path).summary["status"] == "finished"   # released


def test_two_runs_of_other_seeds_into_one_folder_never_mix(tmp_path):
    """Started 0.3 s apart (the probe's race): one runs, the other is refused (exit 2) and
    the folder holds one run's curve, as long as its summary says."""
    for seed in (1, 2):
        (tmp_path / f"s{seed}.toml").write_text(TENSION.replace("seed = 3", f"seed = {seed}"))
    out = tmp_path / "o"
    first = subprocess.Popen(LDPM + ["run", str(tmp_path / "s1.toml"), "-o", str(out), "-q"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    second = subprocess.run(LDPM + ["run", str(tmp_path / "s2.toml"), "-o", str(out), "-q"],
                            capture_output=True, text=True, timeout=120)
    first_err = first.communicate(timeout=120)[1]
    assert sorted([first.returncode, second.returncode]) == [0, 2]
    # either may win: the lock is taken once the modules are loaded
    err = second.stderr if second.returncode == 2 else first_err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert "writing into this folder" in err or "holds the results" in err
    s = json.loads((out / "summary.json").read_text())
    rows = (out / "curve.csv").read_text().splitlines()
    assert s["status"] == "finished" and len(rows) == s["steps"] + 2   # header, step 0


@pytest.mark.parametrize("damage", ["deleted", "truncated"])
def test_a_folder_with_a_run_s_files_but_no_summary_is_refused(tmp_path, capsys, damage):
    run_text(TENSION, tmp_path / "a")
    out = tmp_path / "a" / "o"
    if damage == "deleted":
        (out / "summary.json").unlink()
    else:
        (out / "summary.json").write_text('{"law": "ld')
    other = tmp_path / "b.toml"
    other.write_text(TENSION.replace("seed = 3", "seed = 4"))
    assert main(["run", str(other), "-o", str(out), "-q"]) == 2
    err = _one_line(capsys)
    assert "curve.csv" in err and "--overwrite" in err
    assert main(["run", str(other), "-o", str(out), "-q", "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 4


@pytest.mark.parametrize("damage", ["curve_truncated", "curve_deleted", "summary_deleted",
                                    "summary_says_running"])
def test_resume_of_a_damaged_finished_run_rewrites_it_from_its_checkpoint(tmp_path, capsys,
                                                                           damage):
    res = run_text(TENSION, tmp_path)
    out = res.directory
    curve, summary = (out / "curve.csv").read_bytes(), (out / "summary.json").read_bytes()
    if damage == "curve_truncated":
        (out / "curve.csv").write_bytes(curve[: len(curve) // 2])
    elif damage == "curve_deleted":
        (out / "curve.csv").unlink()
    elif damage == "summary_deleted":
        (out / "summary.json").unlink()
    else:
        (out / "summary.json").write_text(summary.decode().replace('"finished"', '"running"'))
    assert main(["run", str(tmp_path / "case.toml"), "-o", str(out), "-q", "--resume"]) == 0
    err = capsys.readouterr().err
    assert ("curve.csv" if damage.startswith("curve") else "summary.json") in err
    assert "rewritten" in err and err.startswith("ldpm: warning: ") and err.count("\n") == 1
    assert (out / "curve.csv").read_bytes() == curve
    assert (out / "summary.json").read_bytes() == summary


@pytest.mark.parametrize("content", [[1, 2, 3], {"status": "running"}, {"version": 3}],
                         ids=["a_list", "no_keys", "no_status"])
def test_a_foreign_checkpoint_is_one_line_on_resume(tmp_path, capsys, content):
    (tmp_path / "case.toml").write_text(TENSION + "[solver]\nmax_steps = 3\n")
    out = tmp_path / "o"
    assert main(["run", str(tmp_path / "case.toml"), "-o", str(out), "-q"]) == 3
    capsys.readouterr()
    with open(out / CHECKPOINT, "wb") as fh:
        pickle.dump(content, fh)
    assert main(["run", str(tmp_path / "case.toml"), "-o", str(out), "-q", "--resume"]) == 2
    assert "not a checkpoint of ldpm" in _one_line(capsys)


def test_result_save_refuses_another_run_s_folder_unless_overwrite(tmp_path):
    a = run_text(TENSION, tmp_path / "a")
    b = run_text(TENSION.replace("seed = 3", "seed = 5"), tmp_path / "b")
    with pytest.raises(CaseError, match="holds a run's files"):
        a.save(b.directory)
    assert (b.directory / "curve.csv").read_bytes() != (a.directory / "curve.csv").read_bytes()
    a.save(b.directory, overwrite=True)
    assert (b.directory / "curve.csv").read_bytes() == (a.directory / "curve.csv").read_bytes()
    assert sorted(p.name for p in (b.directory / "series").iterdir()) == sorted(
        p.name for p in (a.directory / "series").iterdir())
    (tmp_path / "afile").write_text("x")
    with pytest.raises(CaseError, match="is a file"):
        a.save(tmp_path / "afile")
    assert main(["generate", str(tmp_path / "a" / "case.toml"), "-o", str(tmp_path / "g"),
                 "-q"]) == 0
    with pytest.raises(CaseError, match=r"holds a run's files \(summary.json, particles.csv"):
        a.save(tmp_path / "g")                          # a generation's folder


def test_a_failing_write_names_its_file(tmp_path, capsys):
    """A file-size limit (``ulimit -f``; a full disk alike) once gave 'ldpm: error: : File
    too large'. Set in this process (MPI's start-up needs large files: not under a limit)."""
    import resource

    from ldpm_implicit.pipeline import mpi_rank

    mpi_rank()              # MPI started before the limit
    (tmp_path / "c.toml").write_text(TENSION)
    old = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, old[1]))
    try:
        code = main(["run", str(tmp_path / "c.toml"), "-o", str(tmp_path / "o"), "-q"])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, old)
    assert code == 2
    line = _one_line(capsys)
    assert f"{tmp_path / 'o'}/" in line and "File too large" in line, line


def test_generate_into_a_run_s_folder_is_refused(tmp_path, capsys):
    res = run_text(TENSION, tmp_path)
    (res.directory / "summary.json").unlink()
    assert main(["generate", str(tmp_path / "case.toml"), "-o", str(res.directory)]) == 2
    assert "holds a run's files" in _one_line(capsys)


@pytest.mark.parametrize("what", ["three_particles", "no_particle"])
def test_a_degenerate_mesostructure_is_one_line(tmp_path, capsys, what):
    """The probe's 3-4-particle specimen once 'finished' at 274.94 MPa; a fraction of 0.001
    wrote 0 particles with exit 0."""
    text = TENSION.replace("width = 30.0", "width = 50.0").replace("height = 40.0",
                                                                   "height = 100.0")
    text = text.replace("fraction = 0.36", "fraction = 0.015" if what == "three_particles"
                        else "fraction = 0.0001")
    (tmp_path / "c.toml").write_text(text)
    command = "run" if what == "three_particles" else "generate"
    assert main([command, str(tmp_path / "c.toml"), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = _one_line(capsys)
    assert ("across the specimen's 50 mm side" in err if what == "three_particles"
            else "no particle placed" in err)


def test_a_non_finite_facet_path_is_a_failure_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "p.csv").write_text("eps_N,eps_T,eps_V\n1e300,0,0\n1e300,1e300,0\n")
    out = tmp_path / "f.csv"
    assert main(["facet-path", "--path", str(tmp_path / "p.csv"), "--length", "5",
                 "-o", str(out)]) == 3
    assert "not finite" in _one_line(capsys) and not out.exists()


@pytest.mark.parametrize("kw,match", [
    ({"checkpoint_every": 0}, "checkpoint_every = 0: must be an integer >= 1"),
    ({"checkpoint_every": 2.5}, "checkpoint_every = 2.5"),
    ({"resume": "yes"}, "resume: expected True or False"),
    ({"overwrite": 1}, "overwrite: expected True or False"),
])
def test_wrong_api_arguments_are_one_line_errors(tmp_path, kw, match):
    with pytest.raises(CaseError, match=match):
        run_text(TENSION, tmp_path, **kw)
    assert not (tmp_path / "o" / "summary.json").exists()      # refused before any work


def test_wrong_case_arguments_are_one_line_errors(tmp_path):
    from ldpm_implicit import run

    (tmp_path / "c.toml").write_text(SMALL_TOML)
    with pytest.raises(CaseError, match="overrides: expected a mapping"):
        Case.load(tmp_path / "c.toml", ["specimen.width=40"])
    with pytest.raises(CaseError, match="case: expected an ldpm_implicit.Case"):
        run(str(tmp_path / "c.toml"))
    deep: dict = {}
    for _ in range(3000):
        deep = {"x": deep}
    with pytest.raises(CaseError, match="nested too deep"):
        Case.load(tmp_path / "c.toml", {"specimen.extra": deep})
    (tmp_path / "deep.toml").write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    with pytest.raises(CaseError, match="nested too deep"):
        Case.load(tmp_path / "deep.toml")


@pytest.mark.parametrize("value,allow", [("1" + "0" * 400, False), ("1e300", True)])
def test_a_huge_number_is_one_line(tmp_path, capsys, value, allow):
    (tmp_path / "c.toml").write_text(SMALL_TOML)
    argv = ["run", str(tmp_path / "c.toml"), "-o", str(tmp_path / "o"), "-q",
            "--set", f"specimen.width={value}"] + (["--allow-large"] if allow else [])
    assert main(argv) == 2
    err = _one_line(capsys)
    assert "too large" in err or "more than any machine holds" in err


def test_a_study_rerun_repairs_a_finished_specimen_whose_curve_was_cut(tmp_path, capsys):
    (tmp_path / "fam_a.toml").write_text(TENSION.split("[loading]")[0])
    study = tmp_path / "s.toml"
    study.write_text('families = ["a"]\nseeds = [1]\nprefix = "fam_"\nprocesses = 1\n'
                     '[overrides.loading]\nkind = "tension"\nplatens = "bonded"\n')
    out = tmp_path / "o"
    assert main(["study", str(study), "-o", str(out), "-q"]) == 0
    curve = out / "a" / "seed_1" / "curve.csv"
    whole = curve.read_bytes()
    curve.write_bytes(whole[: len(whole) * 2 // 3])       # rows lost, still a readable CSV
    capsys.readouterr()
    assert main(["study", str(study), "-o", str(out), "-q"]) == 0
    assert "1 specimens run, 0 already done, 0 failed" in capsys.readouterr().out
    assert curve.read_bytes() == whole


def test_wrong_types_inside_the_case_api_are_one_line_errors(tmp_path):
    from test_fuzz import BASE

    with pytest.raises(CaseError, match="option's name must be a non-empty string"):
        Case.from_dict({**BASE, "solver": {"petsc_options": {1: "cg"}}})
    with pytest.raises(CaseError, match="stage 'lattices' is not one of particles"):
        Case.from_dict(BASE).inputs_hash("lattices")
    with pytest.raises(CaseError, match="name: expected a string"):
        Case.from_dict(BASE, name=3)


def test_a_factor_package_missing_from_petsc_is_named_as_missing(tmp_path, capsys):
    """Once reported as 'the system is probably singular' (exit 3)."""
    (tmp_path / "c.toml").write_text(TENSION)
    assert main(["run", str(tmp_path / "c.toml"), "-o", str(tmp_path / "o"), "-q",
                 "--petsc-options", "-ldpm_pc_type lu -ldpm_pc_factor_mat_solver_type "
                 "nosuchpackage"]) == 2
    assert "factor package is missing from this PETSc build" in _one_line(capsys)


def test_a_folder_that_cannot_be_locked_is_written_with_a_warning(tmp_path, capsys,
                                                                  monkeypatch):
    """A file system without flock (some NFS mounts: ENOLCK) is not taken for a second run."""
    import errno
    import fcntl

    def no_locks(*args):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    with pytest.warns(LdpmWarning, match=r"cannot be locked \(No locks available\)"):
        with FolderLock(tmp_path, "run"):
            pass
    assert capsys.readouterr().err == ""          # the API prints nothing
