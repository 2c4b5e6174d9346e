"""Malformed case files: one line naming the field and the range, exit code 2."""

import pytest

from ldpm_implicit.cli import main

GOOD = {
    "seed": "1",
    "specimen.width": "150.0", "specimen.height": "300.0",
    "aggregates.d_min": "4.0", "aggregates.d_max": "9.5", "aggregates.fraction": "0.36",
    "aggregates.elongation.mean": "2.0", "aggregates.elongation.std": "0.0",
    "aggregates.exponent.mean": "2.0", "aggregates.exponent.std": "0.0",
}


def render(values: dict) -> str:
    sections: dict[str, list[str]] = {}
    for key, value in values.items():
        section, _, name = key.rpartition(".")
        sections.setdefault(section, []).append(f"{name} = {value}")
    out = []
    for section, lines in sections.items():
        if section:
            out.append(f"[{section}]")
        out.extend(lines)
    return "\n".join(out) + "\n"


CASES = [
    ("specimen.width", "-1.0", "[specimen] width"),
    ("specimen.height", "0.0", "[specimen] height"),
    ("aggregates.d_min", "-4.0", "[aggregates] d_min"),
    ("aggregates.d_min", "9.5", "[aggregates] d_min"),
    ("aggregates.fraction", "0.0", "[aggregates] fraction"),
    ("aggregates.fraction", "0.95", "[aggregates] fraction"),
    ("aggregates.exponent.mean", "0.5", "[aggregates.exponent] mean"),
    ("aggregates.elongation.mean", "0.9", "[aggregates.elongation] mean"),
    ("aggregates.elongation.std", "-0.1", "[aggregates.elongation] std"),
    ("specimen.width", "5.0", "[aggregates] d_max"),
    ("aggregates.colour", "1.0", "[aggregates] colour"),
    ("aggregates.d_max", '"big"', "[aggregates] d_max"),
    ("seed", "1.5", "seed"),
    ("aggregates.boundary_points", "3", "[aggregates] boundary_points"),
]


@pytest.mark.parametrize("key,value,field", CASES)
def test_bad_value_one_line_error(tmp_path, capsys, key, value, field):
    values = dict(GOOD)
    values[key] = value
    path = tmp_path / "bad.toml"
    path.write_text(render(values))
    assert main(["generate", str(path), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert field in err, err
    assert not (tmp_path / "o").exists()


def test_missing_section_and_bad_toml(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("seed = 1\n[specimen]\nwidth = 1.0\nheight = 1.0\n")
    assert main(["generate", str(path), "-o", str(tmp_path / "o")]) == 2
    assert "[aggregates]" in capsys.readouterr().err
    path.write_text("seed = = 1\n")
    assert main(["generate", str(path), "-o", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["generate", str(tmp_path / "none.toml"), "-o", str(tmp_path / "o")]) == 2


def test_console_script_exit_code(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "bad.toml"
    values = dict(GOOD)
    values["aggregates.fraction"] = "1.5"
    path.write_text(render(values))
    r = subprocess.run([sys.executable, "-m", "ldpm_implicit.cli", "generate", str(path),
                        "-o", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "[aggregates] fraction" in r.stderr
