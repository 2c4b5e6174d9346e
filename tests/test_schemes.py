"""The one-solve IMPL-EX scheme and the explicit-dynamics baseline on a small compressed
specimen (30 x 60 mm, 26 cells): balance and energy columns, the cost of a step, and the two
schemes' agreement up to the peak."""


import numpy as np
import pytest
from support import SMALL_TOML, follow, run_text, specimen

from ldpm_implicit import Case, run
from ldpm_implicit.cli import main
from ldpm_implicit.solvers import implex as implex_scheme

CASE = SMALL_TOML + "[solver]\n"


def _run(tmp_path_factory, solver: str):
    res = run_text(CASE + solver, tmp_path_factory.mktemp("scheme"))
    assert res.exit_code == 0
    return res.summary, res.curve


@pytest.fixture(scope="module")
def implex(tmp_path_factory):
    return _run(tmp_path_factory, 'control = "indirect"\nscheme = "implex"\n'
                                  "stop_post_peak = 0.5\n")


@pytest.fixture(scope="module")
def explicit(tmp_path_factory):
    return _run(tmp_path_factory, 'scheme = "explicit_dynamics"\nstop_post_peak = 0.9\n')


def test_implex_reaches_post_peak_one_solve_per_step(implex):
    s, c = implex
    assert s["complete"] and s["peak_passed"] and "post-peak target" in s["stop_reason"]
    assert c["axial_stress"][-1] <= 0.5 * s["peak_stress"]
    # one factorization a step, plus the cuts and the secant corrections of the steps
    # over 0.3 % (measured 230 for 86 steps; a median of 3.4 a step on the paper specimens)
    assert s["factorizations"] <= 3 * s["steps"]
    # what PETSc made: with the direct default one LU a matrix the scheme built, and the
    # first elastic solve's (its unit platen displacement); no Krylov iterations
    assert s["lu_factorizations"] == s["factorizations"] + 1
    assert s["krylov_iterations"] == 0


def test_implex_balance_columns(implex):
    s, c = implex
    oob, jump = c["out_of_balance"], c["jump"].astype(bool)
    # every unmarked step within the tolerance, and the summary says the same
    assert np.all(oob[~jump] <= 0.01)
    assert s["max_out_of_balance"] == pytest.approx(oob[~jump].max(), rel=1e-3)
    # a marked step is one that was out of balance, or whose out-of-balance did more than
    # 0.2 % of the external work (not a label on in-balance steps); unmarked steps did not
    e = c["external_work"]
    left = e - c["stored_energy"] - c["dissipated_energy"] - c["jump_work"]
    step_work = np.abs(np.diff(left))
    marked = jump[1:]
    assert np.all(step_work[~marked] <= 0.002 * np.abs(e[1:][~marked]) + 1e-9)
    assert np.all((oob[1:][marked] > 0.01) | (np.abs(np.diff(e - c["stored_energy"]
                  - c["dissipated_energy"]))[marked] > 0.002 * np.abs(e[1:][marked])))
    assert s["jump_steps"] == int(jump.sum())
    # the energy residual in summary.json is the one the columns give
    e = c["external_work"][-1]
    closed = (e - c["stored_energy"][-1] - c["dissipated_energy"][-1]
              - c["viscous_work"][-1] - c["kinetic_energy"][-1] - c["jump_work"][-1]) / e
    assert s["energy_residual"] == pytest.approx(closed, abs=1e-6)
    # the steps after a marked one book the work the marked step's out-of-balance does in
    # them as jump work; no other unmarked step books any
    booked = np.diff(c["jump_work"]) != 0.0
    after = np.r_[False, jump[1:-1]] & ~jump[1:]
    assert np.all(~booked[~jump[1:] & ~after]) and np.any(booked[after])
    # the out-of-balance work of a first-order scheme: measured 0.04 % here, up to 1.2 %
    # on the study's paper specimens, 1.8 % on one of the acceptance's (docs/results.md,
    # docs/benchmarks.md; the issue asks for 1 %)
    assert abs(s["energy_residual"]) < 0.01


def test_explicit_dynamics_is_quasi_static_and_closes_energy(explicit):
    s, c = explicit
    assert s["complete"] and s["peak_passed"]
    k = int(np.argmax(c["axial_stress"]))
    # quasi-static before the peak: kinetic energy a small part of the work (measured 0.08 %)
    assert c["kinetic_energy"][k] < 0.01 * c["external_work"][k]
    # central difference conserves energy to round-off plus the trapezoidal work sums
    assert abs(s["energy_residual"]) < 1e-3


def test_implex_peak_agrees_with_explicit_dynamics(implex, tmp_path_factory):
    # explicit dynamics at 60 axial periods per permil, where its rate effect has settled
    # (measured at 15, 30, 60, 120, 240: 27.68, 27.64, 27.27, 27.23, 27.21 MPa); IMPL-EX
    # measured 27.33 MPa, +0.22 % (its step control divided by 2, 4, 8: 27.42, 27.42,
    # 27.46; the defaults before the softening branch's "forces" measure gave 27.75, +1.8 %)
    slow, _ = _run(tmp_path_factory, 'scheme = "explicit_dynamics"\nstop_post_peak = 0.9\n'
                                     "[solver.explicit_dynamics]\n"
                                     "periods_per_permil = 60.0\n")
    assert implex[0]["peak_stress"] == pytest.approx(slow["peak_stress"], rel=0.01)


@pytest.mark.parametrize("text,field", [
    ('scheme = "implex"\ncontrol = "arc_length"\n', "[solver] control"),
    ('scheme = "implex"\n[solver.implex]\ntarget = 0.05\n', "[solver.implex] target"),
    ('scheme = "implex"\n[solver.implex]\nsoftening_target = 0.02\n',
     "[solver.implex] softening_target"),
    ('scheme = "hht"\n', "[solver] scheme"),
    ('scheme = "explicit_dynamics"\n[solver.explicit_dynamics]\ndamping = 2.0\n',
     "[solver.explicit_dynamics] damping"),
    ('scheme = "implex"\nimplex_target = 0.001\n', "moved to [solver.implex] target"),
    ('newton = "modified"\n', "moved to [solver.newton] method"),
    ('scheme = "newton"\n[solver.implex]\ntolerance = 0.0\n', "[solver.implex] tolerance"),
])
def test_bad_scheme_keys(tmp_path, capsys, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(CASE + text)
    assert main(["run", str(path), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err


def _follow(case_data: dict, scheme: str = "newton", **kw):
    """A compression path of ``case_data`` (frictionless, the lateral gauge) with the flat
    settings ``kw``: (result, stress, lateral strain) per step."""
    _, lattice, problem = specimen(case_data)
    res = follow(problem, scheme, **kw)
    problem.destroy()
    stress = np.array([r.force for r in res.records]) / lattice.width
    lateral = np.array([r.gauge for r in res.records]) / lattice.width
    return res, stress, lateral


SPECIMEN = {"seed": 1, "specimen": {"width": 40.0, "height": 80.0},
            "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}}
# the step control before 85ba096 past the peak (each DOF's residual, no marked openings),
# where the steps past the peak fail often enough to exercise the rules that act on failures
FORMER_MEASURE = {"softening_balance": "dofs", "mark_openings": False}


def test_implex_converges_as_its_step_is_halved():
    """Lateral-expansion control on a 40 x 80 mm specimen to 20 % post-peak: halving the
    step control (its targets and its longest step) takes more steps to the peak (at least
    1.2 x: where the error sets the step, it goes as sqrt(target) for an error ~ step^2,
    so about sqrt 2 x; measured 82 -> 114), moves the peak by <= 1 % (measured 28.44 ->
    28.44 MPa) and the stress at lateral strains of 2, 4 and 8 x the one at the peak by
    <= 3 % of the peak (measured 0.71, 0.26, 0.04 %); the peak agrees with explicit
    dynamics at a slow rate (240 axial periods per permil) to 1 % (measured 28.28 MPa:
    +0.56 %). Both converge there: IMPL-EX with its step control divided by 1, 2, 4, 8:
    28.44, 28.44, 28.40, 28.36 MPa, the stress at 2, 4, 8 x within 0.8 % of the peak of
    each other; explicit dynamics at 60, 120, 240 periods per permil: 28.35, 28.31,
    28.28 MPa. A step control ten times looser (no corrections) fails it: peaks of 51.5
    and 48.7 MPa.
    (Seed 10. The seeds' softening branches differ: at seeds 2, 3, 4, 6, 7, 11 and 12 of
    this size they leave their plateau at lateral strains that scatter with any step
    setting, with no trend in the step -- seed 3, this test's specimen until the softening
    branch's measure became "forces", moves its stress at 2 x by 7.6 % of its peak on
    halving that default and by 2.0 % on halving the one before, whose 4 -> 8 halving moves
    it at 8 x by 16 %: a bifurcation of the law's path, not a test of the step.)"""
    seed_10 = {**SPECIMEN, "seed": 10}
    ix = implex_scheme.Settings()
    out = []
    for halved in (1, 2):
        res, stress, lateral = _follow(seed_10, "implex", control="indirect", max_steps=5000,
                                       target=ix.target / halved,
                                       softening_target=ix.softening_target / halved,
                                       max_growth=ix.max_growth / halved)
        assert "post-peak target" in res.stop_reason, res.stop_reason
        k = int(np.argmax(stress))
        at = [np.interp(m * lateral[k], lateral[k:], stress[k:]) for m in (2, 4, 8)]
        out.append((stress[k], np.array(at), k))
    # (the steps to the peak: past it the count is the branch's, 368 -> 489 on one machine
    # and 386 -> 792 on another, the same code)
    (p1, a1, n1), (p2, a2, n2) = out
    assert n2 > 1.2 * n1
    assert abs(p2 / p1 - 1) <= 0.01
    assert np.all(np.abs(a2 - a1) <= 0.03 * p2)
    ref, stress, _ = _follow(seed_10, "explicit_dynamics", stop_post_peak=0.9,
                             periods_per_permil=240.0)
    assert abs(p2 / stress.max() - 1) <= 0.01


def test_explicit_dynamics_stops_at_max_steps_curve_rows():
    """max_steps counts an explicit run's curve rows (one every record_every steps), and a
    run cut there is the longer run up to that row: what lets a benchmark time an explicit
    run to exactly the row where it passed its peak (benchmarks/acceptance_post_peak.py)."""
    runs = [_follow(SPECIMEN, "explicit_dynamics", stop_post_peak=0.9, max_steps=n)
            for n in (20, 40)]
    (short, s20, _), (long, s40, _) = runs
    assert len(s20) == 20 and len(s40) == 40
    assert not short.complete and "maximum number of steps" in short.stop_reason
    assert short.evaluations == 20 * 20
    assert np.array_equal(s20, s40[:20])


def test_a_step_without_equilibrium_takes_a_dynamic_passage(tmp_path):
    """30 x 60 mm, seed 2, 40 % aggregates: steps past the peak stay over 10 % out of balance
    after their corrections; the cells move dynamically at the fixed platen to the next
    equilibrium (measured: passages at step 451 and at each of the last 9 steps, 554-562,
    the final drop, those of 7-50 explicit steps), the damping's work is booked, and the run
    reaches 20 % post-peak with its energy closed (measured +0.26 %).
    Without the passage the run stopped there as diverged. (With each DOF's residual as
    the measure past the peak and no marked openings: with the defaults this specimen
    finds its equilibria without a passage, 403 steps to 20 % post-peak, +0.29 %.)"""
    case = tmp_path / "case.toml"
    case.write_text(CASE.replace("seed = 3", "seed = 2").replace("fraction = 0.36",
                                                                  "fraction = 0.4")
                    + 'control = "indirect"\nscheme = "implex"\n'
                    + '[solver.implex]\nsoftening_balance = "dofs"\nmark_openings = false\n')
    res = run(Case.load(case), tmp_path / "o")
    s, c = res.summary, res.curve
    assert res.exit_code == 0 and s["complete"] and s["reached_20pct_post_peak"]
    assert any("dynamic passage" in f for f in s["failures"])
    step = int(np.flatnonzero(np.diff(c["viscous_work"]) > 0)[0]) + 1
    assert c["jump"][step] == 1 and c["viscous_work"][-1] > 0
    assert abs(s["energy_residual"]) < 0.01


def test_steps_whose_out_of_balance_does_work_are_marked(tmp_path):
    """The energy rule of the step control: with a tolerance of 1e-5 of the external work,
    the steps whose residual work exceeds it must be marked as jumps (on this specimen the
    default 0.2 % marks none by work: measured max 0.02 %), and the marked work booked."""
    text = CASE + 'control = "indirect"\nscheme = "implex"\nstop_post_peak = 0.5\n'
    ra = run_text(text, tmp_path / "a")
    rb = run_text(text + "[solver.implex]\nenergy_tolerance = 1e-5\n", tmp_path / "b")
    assert ra.exit_code == rb.exit_code == 0
    a, b = ra.summary, rb.summary
    assert b["jump_steps"] > a["jump_steps"] + 10
    assert sum("of work in one step" in f for f in b["failures"]) > 0


def test_implex_judges_a_step_past_the_peak_by_its_own_error():
    """Past the peak (from the first 2 % drop below the largest load, as the scheme has it)
    a step's length follows its own error: its out-of-balance less what a zero-length step
    leaves unmoved (a cell no facet holds). Never more than the out-of-balance, equal to it
    before, and smaller on some steps after (measured here: 12 of the 234 steps after the
    drop, by up to 0.94 % of the peak force)."""
    res, stress, _ = _follow(SPECIMEN, "implex", control="indirect", max_steps=5000)
    own = np.array([r.step_error for r in res.records])
    oob = np.array([r.out_of_balance for r in res.records])
    passed = np.maximum.accumulate(stress) * 0.98 > stress
    first = int(np.argmax(passed))
    assert np.all(own[:first] == oob[:first])
    post = slice(first + 1, None)
    assert np.all(own[post] <= oob[post])
    assert np.sum(own[post] < oob[post] - 1e-4) >= 10


def test_chords_of_alternating_points():
    """implex_law.chords (ImplexSettings.chord, off by default): the points whose last two
    increments alternate, with the chord of the last increment clipped to [least, elastic]
    stiffness; a point that kept its direction, a platen point, or one whose last increment
    is ~0 (the elastic stiffness) are told apart."""
    from types import SimpleNamespace

    from ldpm_implicit.mechanics.facet_law import FacetParams
    from ldpm_implicit.solvers.implex_law import chords

    p = FacetParams()
    system = SimpleNamespace(points=np.arange(5), model=SimpleNamespace(
        params=p, platen_point=np.array([False, False, False, False, True])))
    de_prev = np.array([[1e-4, 1e-4, 1e-4, 1e-4, 1e-4], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]])
    de_last = np.array([[-1e-4, 1e-4, -1e-4, -1e-4, -1e-4], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]])
    # point 0: an elastic reversal; 2: its stress did not move (an open gap); 3: it stiffened
    # past E0 (clipped); 4: a platen point
    ds_last = np.array([[-0.5 * p.E0 * 1e-4, 0.0, 0.0, -2 * p.E0 * 1e-4, -p.E0 * 1e-4],
                        [0, 0, 0, 0, 0]])
    alt, kN, kT = chords(system, de_last, de_prev, ds_last, min_stiffness=3e-4)
    assert alt.tolist() == [True, False, True, True, False]
    assert kN[0] == pytest.approx(0.5 * p.E0)
    assert kN[2] == pytest.approx(3e-4 * p.E0)       # the least stiffness
    assert kN[3] == pytest.approx(p.E0)               # clipped to the elastic one
    assert np.allclose(kT, p.alpha * p.E0)           # no shear increment: elastic


def test_extrapolation_leads_where_increments_grow():
    """implex_law.extrapolated: e* = e_n + r De_n, plus r (1 + r) / 2 (De_n - De_n-1) for a
    component whose increment grew (capped at `growth` x r |De_n|); nothing for a point
    whose increments alternate; growth = 0 is the first-order rule."""
    from ldpm_implicit.solvers.implex_law import extrapolated

    r = 2.0
    eps_n = (np.zeros(4), np.zeros(4), np.zeros(4))
    # point 0 grows 1 -> 2 (lead 3 x 1 = 3, under its cap 4); 1 shrinks 2 -> 1 (none);
    # 2 grows 1 -> 10 (lead 27, capped at 20); 3 alternates in e_N (no extrapolation)
    de_prev = np.array([[1.0, 2.0, 1.0, 1.0], [0, 0, 0, 0], [0, 0, 0, 0]])
    de_last = np.array([[2.0, 1.0, 10.0, -1.0], [0, 0, 0, 0], [0, 0, 0, 0]])
    first = extrapolated(eps_n, de_last, de_prev, r)
    lead = extrapolated(eps_n, de_last, de_prev, r, growth=1.0)
    assert first[0].tolist() == [4.0, 2.0, 20.0, 0.0]
    assert lead[0].tolist() == [7.0, 2.0, 40.0, 0.0]
    assert lead[1].tolist() == [0.0] * 4
    assert extrapolated(eps_n, de_last, de_prev, 0.0, growth=1.0) is eps_n


def _next_tau(corrected: bool, err: float, tau: float = 1.0, lam: float = 0.5) -> float:
    """The step length IMPL-EX's rule gives after a step past the peak (1.0) at ``lam`` with
    error ``err``, the step ``tau`` long (the shortest 0.05, the first 1.0)."""
    ix = implex_scheme.Settings()
    factor = implex_scheme.step_factor(ix, err, tau, 0.05, True, lam < ix.softening_below * 1.0,
                                corrected)
    return min(max(tau * factor, 0.05), ix.max_growth * 1.0)


def test_a_step_kept_by_its_corrections_lets_the_next_grow():
    """Past the peak an error between the target and the tolerance holds the next step; a
    step its corrections kept at its length grows the next by ``grow_corrected``; the cap
    still holds."""
    ix = implex_scheme.Settings()
    assert _next_tau(False, 0.009) == 1.0
    assert _next_tau(True, 0.009) == pytest.approx(ix.grow_corrected)
    # within the target, by its error, at least by grow_corrected if corrected
    assert _next_tau(False, 0.0075) == 1.0
    assert _next_tau(True, 0.0075) == pytest.approx(ix.grow_corrected)
    assert _next_tau(True, 0.0075, tau=ix.max_growth) == ix.max_growth


def test_the_softening_branch_aims_at_its_own_target():
    """Below 0.9 x the peak the step aims at ``softening_target`` (0.8 %): an error of 0.5 %
    grows the next step by 0.9 sqrt(0.8 / 0.5); within 0.9 x the peak (a dip before it, or
    the first drop) the same error, over ``target`` (0.2 %), holds it; over the tolerance
    it holds too (past the peak)."""
    ix = implex_scheme.Settings()
    assert ix.target < 0.005 < ix.softening_target < ix.tolerance
    assert _next_tau(False, 0.005) == pytest.approx(0.9 * np.sqrt(ix.softening_target / 0.005))
    assert _next_tau(False, 0.005, lam=0.95) == 1.0
    assert _next_tau(False, 0.02) == 1.0
    # within the target both grow alike
    assert _next_tau(False, 0.001, lam=0.95) == pytest.approx(0.9 * np.sqrt(2.0))
    assert _next_tau(False, 0.001) == ix.grow


def test_near_the_shortest_step_a_step_grows_and_before_the_peak_a_marked_one_halves():
    """The rule's two other branches: a step under 4 x the shortest grows by 1.5 x whatever
    its error (past the peak or not), and over the tolerance before the peak the next
    step is halved (past it, held)."""
    ix = implex_scheme.Settings()
    assert implex_scheme.step_factor(ix, 0.05, 0.1, 0.05, False, False, False) == 1.5
    assert implex_scheme.step_factor(ix, 0.05, 1.0, 0.05, False, False, False) == 0.5
    assert implex_scheme.step_factor(ix, 0.05, 1.0, 0.05, True, True, False) == 1.0


def test_corrections_first_keep_steps_in_balance_past_the_peak():
    """The 40 x 80 mm specimen to 20 % post-peak: steps kept at their length by their
    corrections (measured: 12 of the 175 steps past the peak; 752 factorizations in all,
    807 with the rule off) all started past the peak below 0.9 x it, are unmarked and
    within the tolerance; with the rule off there are none. (With each DOF's residual as
    the measure past the peak and no marked openings, where the steps past the peak fail
    often enough to test the rule: with the defaults 1 step is so kept.)"""
    runs = {}
    for first in (True, False):
        res, stress, _ = _follow(SPECIMEN, "implex", control="indirect", max_steps=5000,
                                 corrections_first=first, **FORMER_MEASURE)
        assert "post-peak target" in res.stop_reason, res.stop_reason
        runs[first] = (res, stress)
    res, stress = runs[True]
    kept = np.array([r.corrected for r in res.records])
    assert kept.sum() >= 3
    # each started (the load of the step before) below 0.9 x the peak so far
    running = np.maximum.accumulate(stress)
    start = np.flatnonzero(kept) - 1
    assert np.all(stress[start] < 0.9 * running[start])
    assert np.all(np.array([r.out_of_balance for r in res.records])[kept] <= 0.01)
    assert not any(r.jump for r, k in zip(res.records, kept) if k)
    assert not any(r.corrected for r in runs[False][0].records)


def test_chords_only_inside_runs_of_marked_steps(monkeypatch):
    """The 40 x 80 mm specimen to 20 % post-peak: the chords are computed for exactly the
    steps that follow ``chord_after`` (3) steps in a row over the tolerance, past the peak and
    below 0.9 x it (measured: 8 of 254 steps), and for none with chord_after = 0. (With
    each DOF's residual as the measure past the peak and no marked openings, where such
    runs are long enough to test the rule: with the defaults 2 steps are due.)"""
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return chords(*args, **kwargs)

    chords = implex_scheme.chords
    monkeypatch.setattr(implex_scheme, "chords", counted)
    res, _, _ = _follow(SPECIMEN, "implex", control="indirect", max_steps=5000,
                        **FORMER_MEASURE)
    oob = np.array([r.out_of_balance for r in res.records])
    load = np.array([r.force for r in res.records])
    peak = np.maximum.accumulate(load)
    passed = np.logical_or.accumulate(load < 0.98 * peak)
    due, run = 0, 0
    for k in range(1, len(load)):
        run = run + 1 if oob[k - 1] > 0.01 else 0
        due += bool(passed[k - 1] and load[k - 1] < 0.9 * peak[k - 1] and run >= 3)
    assert due >= 3 and len(calls) == due
    calls.clear()
    _follow(SPECIMEN, "implex", control="indirect", max_steps=5000, chord_after=0,
            **FORMER_MEASURE)
    assert not calls
