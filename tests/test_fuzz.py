"""Property-based fuzzing of the inputs (hypothesis): every invalid case file, override or
strain path gives exit code 2 and one line, never a traceback, within a bounded time.

Fast profile in `make test`; the long one: HYPOTHESIS_PROFILE=long make test (docs)."""

import copy
import math
import os
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ldpm_implicit import Case, CaseError
from ldpm_implicit.cli import main

settings.register_profile("fast", max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture])
settings.register_profile("long", max_examples=1000, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))

BASE = {"seed": 3, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36},
        "loading": {"kind": "tension", "platens": "bonded"}}
# (dotted key, kind) of the case file's fields (docs/case_file.md)
FIELDS = [("seed", int), ("specimen.width", float), ("specimen.height", float),
          ("aggregates.d_min", float), ("aggregates.d_max", float),
          ("aggregates.fraction", float), ("aggregates.max_tries", int),
          ("aggregates.boundary_points", int), ("aggregates.grading", str),
          ("aggregates.elongation.mean", float), ("aggregates.exponent.std", float),
          ("aggregates.enlargement.absolute", float), ("tessellation.spacing", float),
          ("tessellation.method", str), ("material.law", str), ("material.E0", float),
          ("material.sigma_t", float), ("material.alpha", float), ("loading.kind", str),
          ("loading.platens", str), ("solver.control", str), ("solver.max_steps", int),
          ("solver.scheme", str), ("solver.stop_post_peak", float),
          ("solver.implex.tolerance", float), ("solver.initial_strain_step", float)]

# values no field of the given kind accepts
wrong_type = {
    float: st.one_of(st.text(max_size=8), st.booleans(), st.lists(st.integers(), max_size=3),
                     st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
                     st.sampled_from([math.nan, math.inf, -math.inf])),
    int: st.one_of(st.text(max_size=8), st.booleans(), st.floats(allow_nan=True),
                   st.lists(st.integers(), max_size=3)),
    str: st.one_of(st.integers(), st.floats(), st.booleans(), st.text(max_size=12).filter(
        lambda s: s not in ("fuller", "table", "grid", "classic", "ldpm", "elastic",
                            "tension", "compression", "frictionless", "bonded", "newton",
                            "implex", "explicit_dynamics", "displacement", "indirect",
                            "arc_length", "dissipation", "dissipation_secant"))),
}


def _set(data: dict, key: str, value) -> dict:
    out = copy.deepcopy(data)
    *path, last = key.split(".")
    t = out
    for p in path:
        t = t.setdefault(p, {})
    t[last] = value
    return out


def _toml(data: dict) -> str:
    from ldpm_implicit.studies import dump_toml

    return dump_toml(data) + "\n"


def _exit_2_one_line(tmp_path, capsys, text: str | bytes) -> None:
    case = tmp_path / "fuzz.toml"
    (case.write_bytes if isinstance(text, bytes) else case.write_text)(text)
    t0 = time.monotonic()
    code = main(["run", str(case), "-o", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2, (code, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert time.monotonic() - t0 < 20


@given(field=st.sampled_from(FIELDS), data=st.data())
def test_a_value_of_the_wrong_kind_is_one_line(tmp_path, capsys, field, data):
    key, kind = field
    value = data.draw(wrong_type[kind])
    if isinstance(value, float) and not math.isfinite(value):
        # TOML spells them nan / inf (the writer would not): put the literal in by hand
        lit = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        name = key.rpartition(".")[2]
        text = _toml(_set(BASE, key, 12345)).replace(f"{name} = 12345\n", f"{name} = {lit}\n")
    else:
        text = _toml(_set(BASE, key, value))
    _exit_2_one_line(tmp_path, capsys, text)


@given(section=st.sampled_from(["", "specimen", "aggregates", "tessellation", "material",
                                "loading", "solver"]),
       name=st.from_regex(r"[a-z][a-z_]{0,12}", fullmatch=True))
def test_an_unknown_key_is_one_line(tmp_path, capsys, section, name):
    known = {"": BASE, "specimen": BASE["specimen"], "aggregates": BASE["aggregates"]}
    allowed = {"seed", "name", "specimen", "aggregates", "tessellation", "material",
               "loading", "solver", "width", "height"}
    if name in allowed or name in known.get(section, {}):
        return
    try:
        Case.from_dict(_set(BASE, f"{section}.{name}" if section else name, 1.0))
        return       # a real field of that section (e.g. material.beta): valid input
    except CaseError:
        pass
    _exit_2_one_line(tmp_path, capsys, _toml(_set(BASE, f"{section}.{name}" if section
                                                  else name, 1.0)))


@given(st.one_of(st.binary(max_size=200), st.text(max_size=200)))
def test_any_bytes_as_a_case_file_never_trace(tmp_path, capsys, blob):
    case = tmp_path / "blob.toml"
    (case.write_bytes if isinstance(blob, bytes) else case.write_text)(blob)
    code = main(["run", str(case), "-o", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, (code, err)


@given(st.dictionaries(st.sampled_from([k for k, _ in FIELDS] + ["specimen", "x.y.z", ""]),
                       st.one_of(st.floats(), st.integers(), st.text(max_size=5)),
                       max_size=3))
def test_overrides_raise_only_case_errors(overrides):
    """Any overrides give a valid Case or a CaseError: never another exception."""
    try:
        case = Case.from_dict(BASE, overrides)
    except CaseError as exc:
        assert "\n" not in str(exc)
        return
    assert case.specimen.width > 0 and 0 < case.aggregates.fraction < 1


@given(st.text(alphabet="0123456789.,-eE \nnaif", max_size=120))
def test_strain_path_files_never_trace(tmp_path, capsys, body):
    path = tmp_path / "path.csv"
    path.write_text("eps_N,eps_T,eps_V\n" + body)
    code = main(["facet-path", "--path", str(path), "--length", "5",
                 "-o", str(tmp_path / "f.csv")])
    err = capsys.readouterr().err.strip()
    assert code in (0, 2, 3), (code, err)       # 3: strains beyond what the law evaluates
    if code:
        assert len(err.splitlines()) == 1 and "Traceback" not in err
        assert not (tmp_path / "f.csv").exists()


def _invalid_for(name: str):
    """Values that ``ldpm_implicit.run``'s argument ``name`` must refuse."""
    anything = st.one_of(st.none(), st.text(max_size=4), st.floats(), st.integers(-10, 10),
                         st.booleans(), st.lists(st.integers(), max_size=2))
    if name == "checkpoint_every":
        return anything.filter(lambda v: isinstance(v, bool) or not isinstance(v, int)
                               or v < 1)
    return anything.filter(lambda v: not isinstance(v, bool))


@given(data=st.data(), name=st.sampled_from(["resume", "overwrite", "progress",
                                             "checkpoint_every"]))
def test_wrong_api_arguments_are_one_line_case_errors(tmp_path, data, name):
    from ldpm_implicit import run

    value = data.draw(_invalid_for(name))
    with pytest.raises(CaseError) as err:
        run(Case.from_dict(BASE), tmp_path / "o", **{name: value})
    assert "\n" not in str(err.value) and name in str(err.value)
    assert not (tmp_path / "o").exists()           # refused before anything is written


@given(depth=st.integers(1, 5000), where=st.sampled_from(["overrides", "toml"]))
def test_any_nesting_depth_is_a_case_or_a_case_error(tmp_path, depth, where):
    """The probe's RecursionError at ~600 levels: deep overrides and deep TOML arrays."""
    try:
        if where == "overrides":
            deep: object = 1.0
            for _ in range(depth):
                deep = {"x": deep}
            Case.from_dict(BASE, {"specimen.extra": deep})
        else:
            (tmp_path / "c.toml").write_text("a = " + "[" * depth + "]" * depth + "\n")
            Case.load(tmp_path / "c.toml")
    except CaseError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("length", ["0", "-1", "nan", "inf"])
def test_a_strut_length_out_of_range_is_one_line(tmp_path, capsys, length):
    path = tmp_path / "path.csv"
    path.write_text("eps_N,eps_T,eps_V\n0.001,0,0\n")
    assert main(["facet-path", "--path", str(path), "--length", length,
                 "-o", str(tmp_path / "f.csv")]) == 2
    assert "--length" in capsys.readouterr().err
