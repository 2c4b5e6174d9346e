"""The out-of-balance measures of IMPL-EX ([solver.implex] balance, docs/solvers.md, "The
out-of-balance of the rotations"): each step's reported out-of-balance is the measure of the
residual the committed state leaves, recomputed here from its stresses."""

from __future__ import annotations

import numpy as np
import pytest

from ldpm_implicit.cli import main

CASE = {"seed": 3, "specimen": {"width": 30.0, "height": 60.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}}


def _steps(balance: str, mark_openings: bool = False, max_steps: int = 60,
           states: list | None = None, stop_post_peak: float = 0.5, case_data=CASE,
           softening_balance: str | None = None):
    """60 IMPL-EX steps of a small compression specimen under lateral control: (records, the
    residual of each committed state at the free DOFs, the scale of each step's measure,
    the model, the free DOFs)."""
    from support import follow, specimen

    case, lattice, problem = specimen(case_data)
    system = problem.system
    model = system.model
    asm = system.assembler
    free, fh = asm.free, model.load_direction[asm.free]
    residuals = []

    def on_step(rec, q, state):
        f = asm.internal_force(state.sigma_N, state.sigma_T)
        residuals.append(f[free] - rec.force * fh)
        if states is not None:
            states.append(state)

    if states is not None:
        states.append(system.state)
    res = follow(problem, "implex", on_step=on_step, control="indirect", max_steps=max_steps,
                 stop_post_peak=stop_post_peak, balance=balance,
                 softening_balance=softening_balance or balance, mark_openings=mark_openings)
    problem.destroy()
    force = np.array([r.force for r in res.records])
    floor = 1e-3 * model.params.sigma_t * lattice.width
    scale = np.maximum(np.maximum.accumulate(np.abs(force)), floor)
    return res, np.array(residuals), scale, model, free, lattice


@pytest.mark.parametrize("balance,softening", [("dofs", "dofs"), ("forces", "forces"),
                                                ("dofs", "forces")])
def test_each_step_reports_the_measure_of_its_committed_residual(balance, softening):
    # ("dofs", "forces": the defaults, each DOF's residual up to the softening branch, past
    # the peak below 0.9 x it, the moments over rho on it: 7 of the 96 steps here)
    res, r, scale, model, free, lattice = _steps(balance, softening_balance=softening,
                                                 max_steps=60 if balance == softening
                                                 else 2000)
    reported = np.array([rec.out_of_balance for rec in res.records])
    moment = free % 3 == 2          # the cells' rotations (the platens' are prescribed)
    rho = np.sqrt(lattice.cell_area / (2 * np.pi))[free[moment] // 3]
    forces = np.abs(r).copy()
    forces[:, moment] /= rho
    # the softening branch at each step's start (the load committed before it)
    load = np.array([0.0] + [rec.force for rec in res.records])
    peak = np.maximum.accumulate(load)
    on = (np.logical_or.accumulate(load < 0.98 * peak) & (load < 0.9 * peak))[:-1]
    if balance != softening:          # steps on it, and the measures differ on some
        assert 5 <= on.sum() < len(on) - 10
        assert np.any(forces.max(axis=1)[on] < np.abs(r).max(axis=1)[on])
    measure = np.where(on[:, None], forces if softening == "forces" else np.abs(r),
                       forces if balance == "forces" else np.abs(r))
    assert reported == pytest.approx(measure.max(axis=1) / scale, rel=1e-9, abs=1e-15)
    # the rotations count: in mm a moment is rho (2-5 mm here) x the force at its radius
    # of gyration that makes it, and it is the largest residual of some of these steps
    # (if they were not, both measures would agree everywhere)
    assert np.any(np.abs(r).max(axis=1) > 1.5 * forces.max(axis=1))


def test_the_radius_of_gyration_is_the_lumped_polar_moments():
    from ldpm_implicit.config import parse_case
    from ldpm_implicit.geometry import generate_mesostructure
    from ldpm_implicit.mechanics.model import gyration_radii
    from ldpm_implicit.solvers.problem import lumped_masses
    from ldpm_implicit.tessellation import tessellate

    case = parse_case(CASE)
    lattice = tessellate(case, generate_mesostructure(case)[0])
    m = lumped_masses(lattice, 2.4e-9)
    n = lattice.n_cells
    assert gyration_radii(lattice) == pytest.approx(np.sqrt(m[2:3 * n:3] / m[0:3 * n:3]),
                                                    rel=1e-12)


def test_the_summary_names_its_measure(tmp_path, capsys):
    from support import SMALL_TOML, run_text

    text = SMALL_TOML + '[solver]\ncontrol = "indirect"\nscheme = "implex"\nmax_steps = 5\n'
    path = tmp_path / "case.toml"
    for i, (extra, measure) in enumerate((
            ("", "dofs; forces on the softening branch"),               # the defaults
            ('[solver.implex]\nsoftening_balance = "dofs"\n', "dofs"),
            ('[solver.implex]\nbalance = "forces"\nsoftening_balance = "forces"\n',
             "forces"))):
        s = run_text(text + extra, tmp_path / str(i)).summary     # stops at max_steps
        assert s["out_of_balance_measure"] == measure
    for key in ("balance", "softening_balance"):
        path.write_text(text + f'[solver.implex]\n{key} = "moments"\n')
        assert main(["run", str(path), "-o", str(tmp_path / "bad"), "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"[solver.implex] {key}" in err[0]
    # the flat key of before: one line naming its new place
    path.write_text(text + 'implex_balance = "forces"\n')
    assert main(["run", str(path), "-o", str(tmp_path / "old"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "moved to [solver.implex] balance" in err[0]


def test_steps_across_an_opening_crack_are_marked():
    # past the peak a cracked facet that opens from compression loses friction's shear in
    # one step (docs/theory.md); with implex_mark_openings such a step is marked, and no
    # step is marked for nothing
    def opened_losing_shear(a, b) -> bool:     # the rule, written out here
        return bool(np.any((a.eps_N <= 0) & (b.eps_N > 0) & (np.abs(a.sigma_T) > 1.0)
                           & (np.abs(b.sigma_T) < 0.2 * np.abs(a.sigma_T))))

    states = []
    res, *_ = _steps("forces", mark_openings=True, max_steps=2000, states=states,
                     stop_post_peak=0.2, case_data={**CASE, "seed": 2,
                                                    "specimen": {"width": 40.0,
                                                                 "height": 80.0}})
    assert "post-peak target" in res.stop_reason
    opened = np.array([opened_losing_shear(a, b) for a, b in zip(states, states[1:])])
    jump = np.array([rec.jump for rec in res.records])
    over = np.array([rec.out_of_balance > 0.01 for rec in res.records])
    said = {step for step, why in res.failures if "lost its shear" in why}
    assert opened.sum() >= 3                      # measured: 8 of its 189 steps
    assert np.all(jump[opened | over])
    assert np.all((opened | over)[jump] | np.isin(np.flatnonzero(jump) + 1, [s for s, w in
                  res.failures if "passage" in w or "work" in w]))
    assert said == set(np.flatnonzero(opened & ~over) + 1)
