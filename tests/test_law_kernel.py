"""The compiled stress update of the explicit step (mechanics/law_kernel.py) against the numpy
law it restates (model.evaluate, tangent "none") and the energy sums: the same stresses,
history and energy terms along random strain histories that open, close, crush and unload
every kind of point."""

import numpy as np
import pytest
from support import specimen

from ldpm_implicit.mechanics.law_kernel import CompiledLaw
from ldpm_implicit.solvers.energy import _point_work, elastic_energy
from ldpm_implicit.solvers.static import respond

CASE = {"seed": 2, "specimen": {"width": 30.0, "height": 40.0},
        "aggregates": {"d_min": 4.0, "d_max": 8.0, "fraction": 0.36}}


@pytest.mark.parametrize("platens, law", [("frictionless", "ldpm"), ("bonded", "ldpm"),
                                          ("bonded", "elastic")])
def test_compiled_law_is_the_numpy_law(platens, law):
    case_data = {**CASE, "material": {"law": law}}
    _, lattice, problem = specimen(case_data, platens=platens)
    system = problem.system
    law_c = CompiledLaw(system.model, system.assembler)
    rng = np.random.default_rng(5)
    n = system.model.n_dofs
    # a random walk of the DOFs whose strains reach ~ +-1e-3 (cracks open and close, shear
    # slips, facets crush past eps_c1 = 1.2e-2 only where the walk piles up) with a drift
    # into compression, then unloading, then reversals: every branch of the law
    scale = 4e-4 * lattice.height / 10
    q = np.zeros(n)
    seen = {"open": 0, "crushed": 0, "closed_after_open": 0, "slipping": 0}
    for step in range(120):
        drift = -1.0 if step < 60 else 0.6
        q = q + scale * (rng.standard_normal(n) + 0.3 * drift)
        f_np, res = respond(system, q, "none")
        f_c, new = law_c.respond(q, system.state)
        for name in ("eps_N", "eps_T", "eps_N_max", "eps_T_max", "eps_T_slip", "sigma_N",
                     "sigma_T"):
            a, b = getattr(res.state, name), getattr(new, name)
            assert np.allclose(a, b, rtol=1e-11, atol=1e-13 * (np.abs(a).max() + 1e-300)), \
                name
        assert np.array_equal(res.state.yielded, new.yielded)
        assert np.allclose(f_np, f_c, rtol=1e-10, atol=1e-12 * np.abs(f_np).max())
        w = system.model.kin.weight
        assert np.allclose(law_c.work, _point_work(w, system.state, res.state),
                           rtol=1e-9, atol=1e-14)
        assert np.allclose(law_c.stored, elastic_energy(system, res.state), rtol=1e-10,
                           atol=1e-16)
        old = system.state
        seen["open"] += int(np.sum(res.state.eps_N > 0))
        seen["crushed"] += int(np.sum(res.state.yielded & ~old.yielded))
        seen["closed_after_open"] += int(np.sum((old.eps_N > 0) & (res.state.eps_N <= 0)))
        seen["slipping"] += int(np.sum(np.abs(res.state.eps_T_slip - old.eps_T_slip) > 0))
        system.state = res.state      # both go on from the numpy law's commit
    problem.destroy()
    if law == "ldpm":
        assert min(seen.values()) > 0, seen
