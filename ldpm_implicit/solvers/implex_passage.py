"""IMPL-EX's dynamic passage: where a step finds no equilibrium near it (its out-of-balance
over ``diverged`` after its corrections: a fragment released), the cells move dynamically at
the fixed platen to the next equilibrium (docs/solvers.md, "Step schemes")."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .energy import Committed, account_path
from .explicit_dynamics import relax
from .implex_law import Trial, out_of_balance
from .static import respond


def dynamic_passage(scheme, q: np.ndarray, lam: float, q_new: np.ndarray, err: float,
                    scale: float, floor: float) -> Trial:
    """The passage of an ImplexScheme from the committed (q, lam) after a step to q_new
    that failed with out-of-balance ``err``: the Trial where it ends (its ``passage`` the
    explicit_dynamics.Passage), or where it started with ``err`` if it found no equilibrium
    either (passage.error over ``diverged``: the run stops). Books the start's work along
    the law as jump work, the damping's in ``damping_work``; commits the start's facet
    state.

    (Marking such a step and going on once ran a paper specimen's load to 3.4 x its peak.)
    The cells start from the committed state moved a little along the failed step (the
    mechanism it found), the largest facet strain increment at most ``passage_strain`` x
    sigma_t / E0: the failed step's own solution crushed facets (booked as -1278 x the
    external work of jump work on a paper specimen, and committed as compaction history).
    Then they move at that fixed platen (explicit_dynamics.relax)."""
    system, ix = scheme.system, scheme.ix
    model, asm = system.model, system.assembler
    p, free, fh = model.params, asm.free, scheme.fh
    dq = q_new - q
    de = np.abs(np.array(asm.strains(dq)[:2]))
    alpha = min(1.0, ix.passage_strain * p.sigma_t / p.E0 / max(
        -asm.sum_over_ranks(-float(de.max(initial=0.0)), op="min"), 1e-300))
    q_new = q + alpha * dq
    f_new, res = respond(system, q_new, "none")
    lam_new = float(f_new[free] @ fh) / float(fh @ fh)
    energy = scheme.energy
    before = energy.external - energy.internal
    account_path(energy, system, Committed(q_new, lam_new, f_new, res.state), q, lam,
                 model.load_direction)
    scheme.jump_work += energy.external - energy.internal - before
    system.state = res.state
    passage = relax(system, q_new, f_new, scheme.masses, energy, scale, ix.target,
                    scheme.height, density=scheme.density,
                    weight=scheme.weight_all)
    if passage.error <= ix.diverged:       # marked; the next steps correct the rest
        scheme.damping_work += passage.damping_work
        scheme.evaluations += passage.steps
        q_new, lam_new, f_new = passage.q, passage.lam, passage.f_int
        res = SimpleNamespace(state=passage.state)
        err = out_of_balance(f_new[free] - lam_new * fh, lam_new, scale, floor,
                             scheme.weight)
    return Trial(q_new, lam_new, f_new, res, err, factorizations=0, passage=passage)
