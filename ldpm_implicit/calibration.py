"""``ldpm calibrate FILE -o DIR``: the facet parameters fitted to a concrete's measured
properties, each measured by a scene's run.

FILE::

    [targets]                       # any subset; at most one strength that sets sigma_t
    tensile_strength = 3.0          # MPa: the peak of a tension scene
    fracture_energy = 0.05          # N/mm: the work of fracture of a bending scene
    compressive_strength = 30.0     # MPa: the peak of a compression scene
    [scenes]                        # the case files that measure them, relative to FILE
    tensile_strength = "tension.toml"
    fracture_energy = "beam.toml"
    compressive_strength = "compression.toml"
    [material]                      # optional: the starting parameters (Table 1's if none)
    [calibrate]                     # optional: tolerance = 0.03, max_rounds = 8

Which parameter sets which target (the others stay): a strength in tension (tensile,
splitting or a beam's nominal strength) sets the facets' tensile strength sigma_t; the
fracture energy their characteristic length l_t (G_t = l_t sigma_t^2 / 2 E0: the energy a
facet dissipates per unit area scales with it at a given sigma_t); the compressive strength
the shear-to-tensile ratio r_st = sigma_s / sigma_t, not sigma_c0, because a specimen in
uniaxial compression fails by facets in shear and tension, its facets' compressive cap far
from reached (docs/validation.md measures both sensitivities).

The fit is Broyden's method on the logarithms of the parameters and of the measures, its
first Jacobian the scalings measured on cases/calibration (a strength proportional to
sigma_t, the work of fracture to sigma_t l_t^0.6, the compressive strength to
sigma_t r_st^0.8), updated
after every round: a round runs each target's scene once with the current parameters; the
fit stops when every target is met to ``tolerance`` (its last round is a run of the written
material.toml). Each step is limited to a factor of 2 per parameter. A bending run whose
control jumped over the softening (summary.json ``work_of_fracture_traced`` false) is run
again under CMOD control, and one that fails or jumps there too under the exact dissipation
control; one that none of them traces ends the fit with a one-line error. The fit's runs
write their numbers, not their figures and ParaView files (``FIT_OUTPUT``), unless a scene's
case file has an [output] table of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from .config import Case
from .errors import CaseError
from .io.files import write_json, write_text
from .io.output_settings import NUMBERS_ONLY
from .mechanics.params import RANGES, FacetParams, parse_params
from .tomltable import Table, load_toml

# target -> (its scene's [loading] kind, the summary.json measure, the parameter it sets)
TARGETS = {
    "tensile_strength": ("tension", "peak_stress", "sigma_t"),
    "splitting_strength": ("splitting", "splitting_strength", "sigma_t"),
    "nominal_strength": ("three_point_bending", "nominal_strength", "sigma_t"),
    "fracture_energy": ("three_point_bending", "work_of_fracture", "l_t"),
    "compressive_strength": ("compression", "peak_stress", "r_st"),
}
UNITS = {"fracture_energy": "N/mm"}
# d ln(measure) / d ln(parameter) the laws suggest: Broyden's first Jacobian
# (measured on cases/calibration: the work of fracture rose as l_t^0.6, not as G_t, and the
# compressive strength as r_st^0.74)
SCALING = {("fracture_energy", "sigma_t"): 1.0, ("fracture_energy", "l_t"): 0.6,
           ("compressive_strength", "r_st"): 0.8, ("compressive_strength", "sigma_t"): 1.0}
# a bending run whose control jumped over the softening is run again under these (the exact
# dissipation control traced some of them, but crawled on others: 120 iterations a step at
# 1e-6 mm for minutes; Newton under CMOD fails fast when it stalls)
FALLBACKS = ("cmod",)
# a fit needs every round's value, so there the exact dissipation follows a CMOD run that
# failed too (cases/validation.py's D = 93 mm fit at sigma_t 4.336, l_t 263.4: CMOD fails at
# step 28-31 with either stall window, the exact dissipation traces it in 55 s)
CALIBRATE_FALLBACKS = ("cmod", "dissipation")
# the fit reads its runs' summaries: their figures and ParaView series were a third of the
# example's time (cases/calibration: 50 s with them, 34 s without; docs/case_file.md)
FIT_OUTPUT = {f"output.{k}": v for k, v in NUMBERS_ONLY.items()}
MAX_STEP = math.log(2.0)     # a round changes a parameter by at most this factor (log)


def read_calibration(path: Path) -> dict:
    """The calibration file: targets, their scenes' cases, the start and the settings."""
    root = Table(load_toml(path, "calibration file"), "")
    tt, st = root.table("targets", required=True), root.table("scenes", required=True)
    targets = {}
    for name in list(tt.data):
        if name not in TARGETS:
            raise CaseError(f"[targets] {name}: unknown target (allowed: "
                            + ", ".join(TARGETS) + ")")
        targets[name] = tt.number(name, lo=0.0, lo_open=True,
                                  unit=UNITS.get(name, "MPa"))
    if not targets:
        raise CaseError("[targets]: give at least one (" + ", ".join(TARGETS) + ")")
    setting = [n for n in targets if TARGETS[n][2] == "sigma_t"]
    if len(setting) > 1:
        raise CaseError(f"[targets] {setting[1]}: {setting[0]} already sets sigma_t (one "
                        "strength in tension at a time)")
    cases = {}
    for name in targets:
        file = path.parent / st.get(name, str)
        case = Case.load(file)
        kind = case.require_loading().kind
        if kind != TARGETS[name][0]:
            raise CaseError(f"[scenes] {name} = {st.data[name]!r}: its [loading] kind is "
                            f"{kind!r}; {name} is measured by kind = {TARGETS[name][0]!r}")
        cases[name] = case
    st.finish()
    tt.finish()
    start = parse_params(root.get("material", dict, {}))
    ct = root.table("calibrate")
    tolerance = ct.number("tolerance", 0.03, lo=0.0, hi=0.5, lo_open=True)
    max_rounds = ct.integer("max_rounds", 8, lo=1, hi=100)
    ct.finish()
    root.finish()
    return {"targets": targets, "cases": cases, "start": start, "tolerance": tolerance,
            "max_rounds": max_rounds}


def traced_run(case_of: Callable[[dict], Case], folder: Path, resume: bool = False,
               overwrite: bool = False,
               fallbacks: tuple[str, ...] = FALLBACKS) -> tuple[dict, Path]:
    """(summary, folder) of the run of ``case_of({})`` in ``folder``; a bending run whose
    control jumped over the softening (``work_of_fracture_traced`` false), or that failed,
    is run again under each of ``fallbacks`` in turn (``case_of({"solver.control": c})``, in
    folder_<c>) until one traces it; the last is returned either way (its summary says
    which)."""
    s = run_or_reuse(case_of({}), folder, resume, overwrite)
    for control in fallbacks:
        if s.get("complete") and s.get("work_of_fracture_traced") is not False:
            break
        folder = folder.with_name(f"{folder.name}_{control}")
        s = run_or_reuse(case_of({"solver.control": control}), folder, resume, overwrite)
    return s, folder


def run_or_reuse(case: Case, folder: Path, resume: bool = True,
                 overwrite: bool = False) -> dict:
    """The summary of ``case``'s run in ``folder``. With ``resume`` a run of these inputs
    that failed there is a result and is reused as it is (resumed, it would try again from
    its last checkpoint and report that attempt: docs/validation.md's failed rows once came
    out so, "failed 1 times in a row" with the resumed part's wall time); any other is
    resumed (a finished one restored) or run."""
    from .api import run
    from .io.run_dir import cached_summary

    if resume:
        s = cached_summary(folder, "run", case.inputs_hash("run"))
        if s is not None and s.get("status") == "failed":
            return s
    return run(case, folder, resume=resume and folder.exists(), overwrite=overwrite).summary


def _bounded(name: str, value: float, target: str) -> float:
    lo, hi, lo_open, _ = RANGES[name]
    if not (value > (lo or 0.0) if lo_open else value >= (lo or 0.0)) or (
            hi is not None and value > hi) or not math.isfinite(value):
        raise CaseError(f"calibrate: {target} needs [material] {name} = {value:.4g}, out of "
                        f"its range ({lo}, {hi if hi is not None else 'inf'})")
    return value


def calibrate(path: str | Path, out: str | Path, progress: bool = True) -> dict:
    """Fit the parameters of ``path``'s targets (module doc); writes out/material.toml and
    out/calibration.json, each run in out/runs/. Returns calibration.json's content."""
    path, out = Path(path), Path(out)
    spec = read_calibration(path)
    targets, cases = spec["targets"], spec["cases"]
    names = list(targets)
    params = sorted({TARGETS[n][2] for n in names}, key=["sigma_t", "l_t", "r_st"].index)
    material = spec["start"]
    x = np.log([getattr(material, p) for p in params])
    y_target = np.log([targets[n] for n in names])
    J = np.array([[SCALING.get((n, p), 1.0 if TARGETS[n][2] == p else 0.0)
                   for p in params] for n in names])
    runs, last = [], None
    out.mkdir(parents=True, exist_ok=True)
    for k in range(1, spec["max_rounds"] + 1):
        values = dict(zip(params, np.exp(x).tolist()))
        achieved, done = {}, {}
        for n in names:
            over = {f"material.{p}": v for p, v in values.items()}
            if "output" not in (cases[n].data or {}):
                over.update(FIT_OUTPUT)
            folder = out / "runs" / f"round{k}_{n}"
            source = cases[n].source
            if source in done:      # one run measures every target of its scene
                s, folder = done[source]
            else:
                s, folder = traced_run(lambda extra, source=source, over=over:
                                       Case.load(source, {**over, **extra}), folder,
                                       overwrite=True, fallbacks=CALIBRATE_FALLBACKS)
                done[source] = (s, folder)
            value = s.get(TARGETS[n][1])
            if (not s.get("complete") or value is None or not value > 0
                    or (n == "fracture_energy" and not s.get("work_of_fracture_traced"))):
                raise CaseError(f"calibrate: round {k}, {n}: the run of {cases[n].source} did "
                                f"not complete ({s.get('stop_reason')}); see {folder}")
            achieved[n] = float(value)
            runs.append({"round": k, "target": n, "parameters": values, "value": value,
                         "folder": str(folder.relative_to(out)), "status": s["status"],
                         "control": s.get("control")})
        errors = {n: achieved[n] / targets[n] - 1.0 for n in names}
        if progress:
            print(f"calibrate round {k}: " + ", ".join(f"{p} = {v:.4g}"
                                                      for p, v in values.items())
                  + " -> " + ", ".join(f"{n} {achieved[n]:.4g} ({errors[n]:+.1%})"
                                       for n in names), flush=True)
        y = np.log([achieved[n] for n in names])
        if last is not None:       # Broyden's update from the last round's step
            dx, dy = x - last[0], y - last[1]
            if dx @ dx > 0:
                J = J + np.outer(dy - J @ dx, dx) / (dx @ dx)
        if all(abs(e) <= spec["tolerance"] for e in errors.values()):
            break
        step = np.linalg.lstsq(J, y_target - y, rcond=None)[0]
        step *= min(1.0, MAX_STEP / max(np.abs(step).max(), 1e-300))
        last = (x.copy(), y)
        x = x + step
        for p, v in zip(params, np.exp(x)):
            _bounded(p, float(v), next(n for n in names if TARGETS[n][2] == p))
    met = all(abs(e) <= spec["tolerance"] for e in errors.values())
    fitted = replace(material, **dict(zip(params, np.exp(x).tolist())))
    report = {"file": str(path), "met": met, "rounds": k,
              "runs_total": len({r["folder"] for r in runs}),
              "tolerance": spec["tolerance"], "parameters": {p: getattr(fitted, p)
                                                              for p in params},
              "targets": {n: {"target": targets[n], "achieved": achieved[n],
                              "error": errors[n], "runs": k, "parameter": TARGETS[n][2],
                              "scene": str(cases[n].source)} for n in names},
              "runs": runs}
    write_text(out / "material.toml", material_toml(fitted, path))
    write_json(out / "calibration.json", report)
    if not met:
        worst = max(names, key=lambda n: abs(errors[n]))
        raise CaseError(f"calibrate: {worst} {achieved[worst]:.4g} against {targets[worst]:.4g} "
                        f"({errors[worst]:+.1%}) after {k} rounds ([calibrate] max_rounds); "
                        f"the runs are in {out / 'runs'}")
    return report


def material_toml(p: FacetParams, source: Path) -> str:
    """A [material] table of every facet parameter (a case file's ``[material] file``)."""
    lines = [f"# Facet parameters calibrated by `ldpm calibrate {source}`", "[material]"]
    for name in FacetParams.__dataclass_fields__:
        lines.append(f"{name} = {getattr(p, name)!r}")
    return "\n".join(lines) + "\n"
