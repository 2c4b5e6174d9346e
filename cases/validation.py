"""docs/validation.md from the current code: the scenes past the paper's against published
experiments, several seeds per point.

    python cases/validation.py OUT [--docs]

1. Hoover, Bazant et al. (2013) notched beams, a0/D = 0.3, D = 40, 93, 215 mm (4-10 mm
   aggregates, cases/size_effect.py's full set): with Table 1's facets, then with sigma_t and
   l_t calibrated (``ldpm calibrate``) on the D = 93 mm beam's sigma_N and work of fracture,
   predicting the other depths; Bazant's size-effect law fitted to both.
2. Platen friction (van Mier et al. 1997): cases/platen_effect.py's full set.
3. Splitting against direct tension: f_st of disks against f_t of bonded prisms, same
   concrete, three seeds.
4. Which facet parameter sets the compressive strength: r_st against sigma_c0.
5. The methods on the new scenes: every control and scheme on a beam and a disk, where each
   fails, and IMPL-EX's peak and work of fracture as its step is halved.

Every run is resumed (or reused) in OUT; ``--docs`` rewrites docs/validation.md.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

from ldpm_implicit import Case
from ldpm_implicit.calibration import run_or_reuse

ROOT = Path(__file__).resolve().parents[1]
# Hoover et al. 2013 as the issue reports them second-hand (not checked against the paper
# here: no copy of it or its data on this machine): D (mm) -> (sigma_N MPa, work of
# fracture N/mm), a0/D = 0.3
HOOVER = {93.0: (3.03, 0.126), 215.0: (2.50, 0.138)}
SEEDS = (1, 2, 3)


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "cases" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(data: dict, folder: Path, overrides: dict | None = None) -> dict:
    return run_or_reuse(Case.from_dict(data, overrides, name=data.get("name", folder.name)),
                        folder)


def hoover(out: Path) -> dict:
    """Section 1: Table 1, the calibration on D = 93 mm, the predictions."""
    se = _module("size_effect")
    table1 = se.main(out / "table1", quick=False)
    cal_dir = out / "calibration"
    cal_dir.mkdir(parents=True, exist_ok=True)
    beam = se.beam(93.0, se.FULL, 1)
    text = _toml(beam)
    (cal_dir / "beam93.toml").write_text(text)
    sigma_n, w_f = HOOVER[93.0]
    (cal_dir / "calibrate.toml").write_text(
        f"[targets]\nnominal_strength = {sigma_n}\nfracture_energy = {w_f}\n[scenes]\n"
        'nominal_strength = "beam93.toml"\nfracture_energy = "beam93.toml"\n')
    from ldpm_implicit.calibration import calibrate

    report_path = cal_dir / "out" / "calibration.json"
    report = (json.loads(report_path.read_text()) if report_path.exists() else
              calibrate(cal_dir / "calibrate.toml", cal_dir / "out"))
    params = report["parameters"]
    from ldpm_implicit.calibration import traced_run

    rows = []
    material = {f"material.{k}": v for k, v in params.items()}
    for D in (40.0, 93.0, 215.0):
        for seed in SEEDS:
            data = se.beam(D, se.FULL, seed)
            s, _ = traced_run(lambda extra, data=data: Case.from_dict(
                data, {**material, **extra}, name=data["name"]),
                out / "calibrated" / f"D{D:g}_seed{seed}", resume=True)
            rows.append((D, seed, s["peak_load"], s["nominal_strength"],
                         s["work_of_fracture"], s["complete"],
                         bool(s["work_of_fracture_traced"]), s["control"]))
    return {"table1": table1["rows"], "calibrated": rows, "calibration": report}


def _toml(data: dict) -> str:
    """A case mapping as TOML (tables of numbers and strings, as the scripts make them)."""
    lines = [f"{k} = {json.dumps(v)}" for k, v in data.items() if not isinstance(v, dict)]

    def table(name, t):
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {json.dumps(v)}" for k, v in t.items() if not isinstance(v, dict))
        for k, v in t.items():
            if isinstance(v, dict):
                table(f"{name}.{k}", v)

    for k, v in data.items():
        if isinstance(v, dict):
            table(k, v)
    return "\n".join(lines) + "\n"


def splitting(out: Path) -> list:
    agg = {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36, "enlargement": {"absolute": 1.0}}
    rows = []
    for seed in SEEDS:
        disk = _run({"seed": seed, "specimen": {"shape": "disk", "diameter": 100.0},
                     "aggregates": agg, "loading": {"kind": "splitting", "strip_width": 10.0}},
                    out / f"disk_seed{seed}")
        prism = _run({"seed": seed, "specimen": {"width": 50.0, "height": 100.0},
                      "aggregates": agg, "loading": {"kind": "tension", "platens": "bonded"}},
                     out / f"tension_seed{seed}")
        rows.append((seed, disk["splitting_strength"], prism["peak_stress"],
                     disk["complete"] and prism["complete"]))
    return rows


def compressive_sensitivity(out: Path) -> dict:
    base = ROOT / "cases" / "calibration" / "compression.toml"
    res = {}
    for label, over in (("table1", {}), ("sigma_c0 x 0.5", {"material.sigma_c0": 50.0}),
                        ("r_st x 0.8", {"material.r_st": 1.52})):
        folder = out / label.replace(" ", "_")
        res[label] = run_or_reuse(Case.load(base, over), folder)["peak_stress"]
    return res


def methods(out: Path) -> list:
    """Every method on the quick D = 80 mm beam and a 60 mm disk."""
    se = _module("size_effect")
    beam = se.beam(80.0, se.QUICK, 1)
    disk = {"seed": 1, "specimen": {"shape": "disk", "diameter": 60.0}, "aggregates": se.QUICK,
            "loading": {"kind": "splitting", "strip_width": 4.0}}
    variants = [("newton", "dissipation_secant", {}), ("newton", "dissipation", {}),
                ("newton", "GAUGE", {"solver.newton.max_growth": 3.0}),
                ("newton", "displacement", {}),
                ("implex", "GAUGE", {}),
                ("implex", "GAUGE", {"solver.implex.target": 0.001,
                                     "solver.implex.softening_target": 0.004}),
                ("implex", "GAUGE", {"solver.implex.target": 0.0005,
                                     "solver.implex.softening_target": 0.002})]
    rows = []
    for scene, data, gauge, measure in (("beam D = 80", beam, "cmod", "work_of_fracture"),
                                        ("disk D = 60", disk, "indirect",
                                         "splitting_strength")):
        for k, (scheme, control, extra) in enumerate(variants):
            control = gauge if control == "GAUGE" else control
            over = {"solver.scheme": scheme, "solver.control": control, **extra}
            folder = out / f"{scene.split()[0]}_{k}_{scheme}_{control}"
            s = _run(data, folder, over)
            rows.append({"scene": scene, "scheme": scheme, "control": control,
                         "settings": extra, "status": s["status"], "peak_load": s["peak_load"],
                         "measure": s.get(measure), "stop_load": s.get(
                             "work_of_fracture_stop_load_fraction"),
                         "steps": s["steps"], "factorizations": s.get("factorizations"),
                         "max_out_of_balance": s.get("max_out_of_balance"),
                         "jumps": s.get("jump_steps"), "wall_s": s["wall_time_s"],
                         "stop_reason": s["stop_reason"]})
    return rows


def main(out: str | Path, docs: bool = False) -> dict:
    out = Path(out)
    t0 = time.perf_counter()
    result = {"hoover": hoover(out / "hoover"),
              "platens": _module("platen_effect").main(out / "platens", quick=False),
              "splitting": splitting(out / "splitting"),
              "compressive": compressive_sensitivity(out / "compressive"),
              "methods": methods(out / "methods"),
              "wall_s": time.perf_counter() - t0}
    (out / "validation.json").write_text(json.dumps(result, indent=1, default=str))
    if docs:
        from validation_report import write_report

        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
        write_report(result, out, ROOT / "docs", commit)
    return result


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main(sys.argv[1] if len(sys.argv) > 1 else "out/validation", "--docs" in sys.argv)
