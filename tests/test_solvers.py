"""Quasi-static solvers: path following through a snap-back, energy, history, convergence."""

import numpy as np
import pytest
from support import chain_problem, follow, specimen

from ldpm_implicit.cases_lib import Chain
from ldpm_implicit.mechanics.params import FacetParams
from ldpm_implicit.solvers.newton import NewtonSettings
from ldpm_implicit.solvers.static import make_system

P = FacetParams()


def run_chain(n, control, petsc_options=None, **kw):
    chain = Chain(n)
    problem = chain_problem(chain, P, petsc_options)
    result = follow(problem, control=control, initial_strain_step=2e-6, stop_post_peak=0.1,
                    **kw)
    problem.destroy()
    return chain, result


def closed_form_error(chain, result):
    F = np.array([r.force for r in result.records])
    d = np.array([r.displacement for r in result.records])
    k = int(np.argmax(F))
    softening = np.arange(len(F)) > k
    return np.abs(d - chain.closed_form(P, F / chain.b, softening)).max() / d[k], F, d, k


@pytest.mark.parametrize("control", ["indirect", "dissipation", "dissipation_secant"])
def test_chain_snap_back_follows_the_closed_form(control):
    chain, result = run_chain(20, control)
    err, F, d, k = closed_form_error(chain, result)
    assert "post-peak target" in result.stop_reason, result.stop_reason
    assert err < 0.01
    assert d[k:].min() < 0.7 * d[k]                 # through the snap-back
    assert F[-1] < 0.1 * F[k] * 1.01
    assert abs(F[k] / chain.b / (0.95 * P.sigma_t) - 1) < 1e-5   # the first event exactly


@pytest.mark.parametrize("control", ["indirect", "dissipation"])
def test_explicit_softening_follows_the_snap_back_within_its_tolerance(control):
    """The held tensile history lags the softening (by less once extrapolated); with the
    residual it may leave capped at 0.5 % of the peak force (the default) the path stays
    within 1.5 % of the closed form (measured 1.00 % indirect, extrapolated; 1.04 %
    dissipation, held constant), and every step converges in a few iterations (measured
    <= 4), which is the point of the scheme."""
    chain, result = run_chain(20, control, softening="explicit")
    err, F, d, k = closed_form_error(chain, result)
    assert "post-peak target" in result.stop_reason, result.stop_reason
    assert d[k:].min() < 0.7 * d[k]
    assert err < 0.015
    assert max(r.iterations for r in result.records) <= 8
    assert result.loose_steps == 0


@pytest.mark.parametrize("control", ["displacement", "arc_length"])
def test_methods_that_cannot_turn_the_snap_back_report_it(control):
    chain, result = run_chain(20, control)
    F = np.array([r.force for r in result.records])
    reached = F[-1] < 0.5 * F.max()
    jumped = any(r.jump for r in result.records)
    # either stopped with a stated reason before the descending branch, or flagged the jump
    assert (not reached and "failed" in result.stop_reason) or jumped
    assert result.failures


def test_relaxation_lets_displacement_control_jump_and_keeps_the_energy():
    """Where displacement control gives up at the snap-back, relaxation at the fixed platen
    displacement lets the chain jump (flagged) until it is in equilibrium again, on the
    closed-form softening branch; displacement control then follows that branch, and the
    damping's work closes the energy balance."""
    chain = Chain(20)
    problem = chain_problem(chain, P)
    result = follow(problem, control="displacement", initial_strain_step=2e-6,
                    stop_post_peak=0.0, relaxation_steps=500, max_steps=55)
    problem.destroy()
    relaxed = [r for r in result.records if r.control == "relaxation"]
    assert relaxed and all(r.jump for r in relaxed)
    assert any("relaxing" in msg for _, msg in result.failures)
    assert all(abs(r.displacement - relaxed[0].displacement) < 1e-12 for r in relaxed)
    after = [r for r in result.records if r.step > relaxed[-1].step]
    peak = max(r.force for r in result.records)
    assert len(after) > 10 and after[-1].force < 0.2 * peak
    # on the closed-form branch down to 1 % of the peak (below it d(F) of the exponential
    # tail is too ill-conditioned to compare: there d grows by half of d[0] per 1000x drop
    # of F)
    F = np.array([r.force for r in after if r.force > 0.01 * peak])
    d = np.array([r.displacement for r in after if r.force > 0.01 * peak])
    assert len(F) > 5
    assert np.abs(d - chain.closed_form(P, F / chain.b, np.ones(len(F), bool))).max() \
        < 0.01 * d[0]
    for r in result.records:
        balance = r.elastic_energy + r.dissipated + r.viscous
        assert abs(r.external_work - balance) <= 1e-4 * abs(r.external_work) + 1e-12
    assert relaxed[-1].viscous > 0.3 * relaxed[-1].external_work   # the released energy


def test_without_snap_back_displacement_control_passes():
    chain, result = run_chain(3, "displacement")          # (n - 1) < E0 / H: no snap-back
    err, F, d, k = closed_form_error(chain, result)
    assert "post-peak target" in result.stop_reason and err < 0.01


@pytest.mark.parametrize("control", ["indirect", "dissipation"])
def test_energy_balance_every_step(control):
    chain, result = run_chain(20, control)
    for r in result.records:
        balance = r.elastic_energy + r.dissipated
        assert abs(r.external_work - balance) <= 0.01 * abs(r.external_work) + 1e-12
    # closed form along the softening branch, stress sigma everywhere (series):
    # stored = sigma^2 b (n + 1) s / (2 E0) (every facet unloads with slope E0), and the weak
    # facet has dissipated b s [s_w^2/(2 E0) + (s_w/H)(s_w - sigma) - sigma^2/(2 E0)]
    model = chain.model(P)
    s_w, H = model.const.sigma_t[2 * chain.weak], model.const.H_t[2 * chain.weak]
    F = np.array([r.force for r in result.records])
    k = int(np.argmax(F))
    g_total = chain.b * chain.s * (s_w**2 / (2 * P.E0) + s_w**2 / H)
    for r in result.records[k + 1:]:
        sig = r.force / chain.b
        stored = sig**2 * chain.b * (chain.n + 1) * chain.s / (2 * P.E0)
        dissipated = chain.b * chain.s * (s_w**2 / (2 * P.E0) + s_w / H * (s_w - sig)
                                          - sig**2 / (2 * P.E0))
        # 2 %: the work is integrated by the trapezoidal rule per step, and the dissipation
        # controls take long steps on the exponential tail (1.5 % measured at the last one)
        assert abs(r.elastic_energy - stored) <= 0.02 * g_total
        assert abs(r.dissipated_tension - dissipated) <= 0.02 * g_total
        assert abs(r.dissipated_compression) <= 1e-9 * g_total


def test_rerunning_a_failed_step_gives_the_same_result():
    """A step that fails (too few iterations) and is retried at half length gives what a run
    with that half length gives from the same state: failures leave no trace."""
    chain = Chain(6)
    out = []
    for max_it in (2, 30):
        problem = chain_problem(chain, P)
        res = follow(problem, control="displacement", initial_strain_step=4e-6, max_steps=12,
                     stop_post_peak=0, fallback=False, max_iterations=max_it,
                     tol_force_loose=0.0)
        out.append(res)
        problem.destroy()
    failed, clean = out
    assert failed.failures                       # the 2-iteration run had to cut steps
    # compare the states at equal platen displacement
    d_clean = {round(r.displacement, 14): r.force for r in clean.records}
    common = [(r.force, d_clean[round(r.displacement, 14)]) for r in failed.records
              if round(r.displacement, 14) in d_clean]
    assert common
    for a, b in common:
        assert abs(a - b) <= 1e-9 * abs(b)


def test_newton_converges_quadratically_on_a_hardening_step():
    """Compression of the chain past sigma_c0 on the exponential compaction branch: smooth,
    so the residual ratio r_k+1 / r_k^2 stays bounded."""
    from dataclasses import replace

    from ldpm_implicit.solvers.controls import displacement_control
    from ldpm_implicit.solvers.newton import newton_step
    from ldpm_implicit.solvers.static import respond

    chain = Chain(4)
    model = chain.model(P)
    model = replace(model, load_direction=-model.load_direction)      # compression
    system = make_system(model)
    q = np.zeros(model.n_dofs)
    respond(system, q)
    free = system.assembler.free
    eps_c1 = P.kappa_c0 * P.sigma_c0 / P.E0
    target = 1.5 * eps_c1 * chain.height
    res = newton_step(system, q, 0.0, model.load_direction,
                      displacement_control(model.load_direction[free], target),
                      NewtonSettings(tol_force=1e-12, line_search=0), 1.0)
    r = np.array(res.residuals)
    assert res.converged and len(r) >= 4
    tail = r[-4:]
    ratios = tail[1:] / tail[:-1] ** 2
    assert np.all(ratios[np.isfinite(ratios)] < 1e3 / max(tail[0], 1e-300))
    # superlinear: each residual far below the previous one
    assert np.all(tail[1:] < 0.2 * tail[:-1])


def test_a_stalled_step_ends_once_no_iterate_is_better_and_none_acceptable():
    """``stall``: on the chain's hardening step with a tolerance no iterate meets, the
    iterations end 5 after the least residual (round-off is reached in a few) with that
    same least residual and a reason that says so; with a loose tolerance the least meets,
    they run to the cap as without ``stall`` (the step is accepted on it)."""
    from dataclasses import replace

    from ldpm_implicit.solvers.controls import displacement_control
    from ldpm_implicit.solvers.newton import newton_step
    from ldpm_implicit.solvers.static import respond

    chain = Chain(4)
    model = chain.model(P)
    model = replace(model, load_direction=-model.load_direction)      # compression

    def step(**kw):
        system = make_system(model)
        q = np.zeros(model.n_dofs)
        respond(system, q)
        free = system.assembler.free
        target = 1.5 * P.kappa_c0 * P.sigma_c0 / P.E0 * chain.height
        settings = NewtonSettings(tol_force=1e-200, tol_energy=0.0, line_search=0,
                                  max_iterations=60, **kw)
        res = newton_step(system, q, 0.0, model.load_direction,
                          displacement_control(model.load_direction[free], target), settings,
                          1.0)
        system.destroy()
        return res

    capped = step(tol_force_loose=1e-200)
    stalled = step(tol_force_loose=1e-200, stall=5)
    assert not capped.converged and capped.iterations == 60
    assert not stalled.converged and stalled.iterations < 30
    least = min(stalled.residuals)
    assert least == min(capped.residuals)
    assert stalled.residuals.index(least) + 1 + 5 == stalled.iterations
    assert "stalled 5 after its least" in stalled.reason
    loose = step(stall=5)
    assert loose.converged and loose.loose and loose.iterations == 60


def test_linearly_implicit_step_solves_the_damped_linear_problem_at_once():
    """The relaxation's step across a jump of the law is one Newton iteration of the damped
    problem; on an elastic chain from the virgin state that problem is (1 + c) K q = lambda
    f_hat at the fixed platen, so one step lands on the elastic solution, whatever c (to the
    1e-6 E0 floor of the tangent, model.TANGENT_FLOOR: measured 8e-6 relative here)."""
    from ldpm_implicit.solvers.controls import displacement_control
    from ldpm_implicit.solvers.newton import linearly_implicit_step
    from ldpm_implicit.solvers.static import respond, solve_free

    chain = Chain(3)
    model = chain.model(P)
    system = make_system(model)
    free, fh = system.assembler.free, model.load_direction[system.assembler.free]
    # at q0 all of delta stretches the platen facet (a quarter of the height): 40 % of sigma_t
    delta = 0.05 * P.sigma_t / P.E0 * chain.height
    respond(system, np.zeros(model.n_dofs))
    unit = solve_free(system, fh)
    exact_q, exact_lam = np.zeros(model.n_dofs), delta / float(fh @ unit)
    exact_q[free] = exact_lam * unit
    q0 = delta * model.load_direction                        # the platen moved, cells not
    for c in (0.1, 10.0):
        step = linearly_implicit_step(system, q0, 0.0, model.load_direction,
                                      displacement_control(fh, 0.0), False, c)
        assert step.converged and step.loose and step.iterations == 1
        f, _ = respond(system, step.q, "none", False, c)
        scale = abs(step.lam)
        assert np.abs(f[free] - step.lam * fh).max() <= 5e-5 * scale
        assert abs(model.load_direction @ (step.q - q0)) <= 1e-12 * delta
        assert np.abs(step.q - exact_q).max() <= 5e-5 * delta
        assert abs(step.lam / (1 + c) - exact_lam) <= 5e-5 * scale
    system.destroy()


def test_explicit_softening_peak_within_its_tolerance_of_explicit_dynamics():
    """Newton with explicit softening, against explicit dynamics of the same model (a
    different scheme): the compression peak of a 30 x 60 mm specimen at tolerances 1, 0.5,
    0.25 % measured 28.02, 27.61, 27.43 MPa against 27.71 (+1.1 .. -1.0 %), and a tighter
    tolerance takes shorter steps. The reference is explicit dynamics converged in its time
    step: 27.71 MPa at safety 0.5, 0.25 and 0.1 (of 2 / omega_max); at the default 0.8 this
    26-cell specimen peaks at 27.58 (-0.46 %; the paper specimen within 0.2 % at 0.8 -> 0.3:
    docs/benchmarks.md). The convergence test of the study's scheme is in test_schemes.py."""
    data = {"seed": 3, "specimen": {"width": 30.0, "height": 60.0},
            "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}}
    case, lattice, problem = specimen(data)
    ref = follow(problem, "explicit_dynamics", stop_post_peak=0.9, safety=0.5)
    problem.destroy()
    reference = ref.peak_force / lattice.width
    peaks, steps = [], []
    for tolerance in (0.01, 0.005, 0.0025):
        case, lattice, problem = specimen(data)
        result = follow(problem, control="indirect", explicit_tolerance=tolerance,
                        relaxation_steps=300, stop_post_peak=0.9, softening="explicit")
        problem.destroy()
        assert "post-peak target" in result.stop_reason, result.stop_reason
        peaks.append(result.peak_force / lattice.width)
        steps.append(len(result.records))
    assert np.all(np.abs(np.array(peaks) / reference - 1) < 0.015)
    assert steps[0] < steps[1] < steps[2]           # a tighter tolerance, shorter steps


def test_loose_steps_in_a_row_hand_over_to_relaxation_and_back():
    """A force tolerance no step can reach (1e-200: 1e-15 was reached on this 3-cell chain
    by one factor package or the other, as the BLAS rounded) makes every step a loose one:
    after five the control hands over to relaxation, whose damped Newton cannot converge
    either, so it takes a linearly implicit step; in equilibrium again the control resumes,
    and the path is still the closed form (no snap-back with n = 3)."""
    chain, result = run_chain(3, "displacement", relaxation_steps=50, fallback=False,
                              tol_force=1e-200, tol_energy=0.0, max_iterations=4)
    messages = [m for _, m in result.failures]
    assert any("5 steps in a row only reached the loose tolerance" in m for m in messages)
    assert any("linearly implicit step" in m for m in messages)
    relaxed = [r for r in result.records if r.control == "relaxation"]
    assert relaxed and all(r.jump for r in relaxed)
    assert result.records[-1].control == "displacement"
    assert "post-peak target" in result.stop_reason, result.stop_reason
    err, F, d, k = closed_form_error(chain, result)
    assert err < 0.01


def test_wall_time_limit_is_checked_before_each_attempt():
    """A limit already passed when the first attempt would start (the set-up's elastic
    solves take longer than 1 ns): the run stops before it and says why."""
    chain, result = run_chain(20, "indirect", max_wall_time=1e-9)
    assert "wall-time limit" in result.stop_reason
    assert result.records == [] and result.iterations == 0
