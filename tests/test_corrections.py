"""IMPL-EX's corrections on a kept factorization (implex_law.correct with
``corrections_matrix`` "step" and "anderson") where the answer is known: an elastic lattice,
whose internal force is linear, with a factorized matrix twice the true stiffness. The first
modified iteration makes the load exact and from then on halves the displacements' error: an
error map with two eigenvalues (0 and 1/2), which Anderson's mixing of three iterates (two
differences) removes exactly."""

import numpy as np
import pytest
from support import SMALL_TOML, specimen

from ldpm_implicit.solvers.implex_law import (
    Trial,
    anderson_mix,
    correct,
    law_at,
    linear_law,
    out_of_balance,
)
from ldpm_implicit.solvers.implex_settings import Settings
from ldpm_implicit.solvers.static import solve_free
from ldpm_implicit.tomltable import tomllib


@pytest.fixture(scope="module")
def wrong_matrix():
    """(system, trial, c, scale): the small specimen's system with 2 x its elastic stiffness
    factorized, and a trial off equilibrium on the displacement control's constraint."""
    data = tomllib.loads(SMALL_TOML)
    _, _, problem = specimen({k: v for k, v in data.items() if k != "loading"})
    system = problem.system
    asm = system.assembler
    fh = system.model.load_direction[asm.free]
    _, S = linear_law(system, asm.strains(np.zeros(system.model.n_dofs)))
    asm.tangent(S)
    unit = solve_free(system, fh)                 # the true elastic response to f_hat
    lam = 1.0                                      # N/mm: far below the first facet's strength
    rng = np.random.default_rng(0)
    push = rng.standard_normal(unit.size) * 1e-3 * np.abs(unit).max()
    push -= fh * (fh @ push) / (fh @ fh)           # on the constraint: fh . dq = 0
    q = np.zeros(system.model.n_dofs)
    q[asm.free] = lam * unit + push
    f, res = law_at(system, q)
    lam_trial = 1.3 * lam
    scale = lam
    err = out_of_balance(f[asm.free] - lam_trial * fh, lam_trial, scale, 1e-12)
    asm.tangent(2.0 * S)                           # the matrix the corrections keep
    yield system, Trial(q, lam_trial, f, res, err), fh, scale
    problem.destroy()


def _errors(wrong_matrix, matrix: str, iterations: int) -> float:
    system, trial, c, scale = wrong_matrix
    ix = Settings(corrections_matrix=matrix, corrections=iterations, target=1e-14,
                  softening_target=1e-14)
    out = correct(system, trial, c, ix, scale, 1e-12)
    assert out.factorizations == 0                 # the kept matrix, never refactored
    return out.err


def test_modified_iterations_on_a_matrix_twice_too_stiff_halve_the_error(wrong_matrix):
    e = [_errors(wrong_matrix, "step", k) for k in (1, 2, 3, 4)]
    # after the first the load is exact and the displacements' error halves (the tangent's
    # floor, 1e-6 E0, and rounding move the ratio by less than 1e-4)
    assert e[2] / e[1] == pytest.approx(0.5, abs=1e-3)
    assert e[3] / e[2] == pytest.approx(0.5, abs=1e-3)


def test_anderson_mixing_solves_the_linear_problem_in_three_iterations(wrong_matrix):
    start = wrong_matrix[1].err
    plain = _errors(wrong_matrix, "step", 3)
    mixed = _errors(wrong_matrix, "anderson", 3)
    # measured: 0.097 and 2.0e-8 x the trial's error (the tangent's floor sets the latter)
    assert plain > 0.05 * start
    assert mixed < 1e-6 * start


def test_anderson_mix_is_zero_for_one_iterate_and_keeps_the_constraint():
    rng = np.random.default_rng(1)
    c = rng.standard_normal(6)
    on = [v - c * (c @ v) / (c @ c) for v in rng.standard_normal((4, 6))]   # c . v = 0
    assert not np.any(anderson_mix([on[0]], [on[1]], [rng.standard_normal(6)]))
    x0 = rng.standard_normal(6)
    xs = [x0, x0 + on[0], x0 + on[1]]
    mix = anderson_mix(xs, [on[1], on[2], on[3]], list(rng.standard_normal((3, 6))))
    assert abs(c @ mix) < 1e-12 * np.abs(mix).max()


def test_anderson_depth_is_checked():
    from ldpm_implicit.errors import CaseError

    with pytest.raises(CaseError, match=r"anderson_depth.*\[1, 20\]"):
        Settings(anderson_depth=0)
