"""IMPL-EX's step control, ``[solver.implex]`` of a case file (docs/solvers.md, "Step
schemes" and the sections named below). Tolerances are out-of-balance forces x the largest
platen force so far; step lengths are in the control's unit, relative to its first step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..errors import CaseError
from ..settings import Checked, setting

BALANCES = ("dofs", "forces")


@dataclass(frozen=True)
class Settings(Checked):
    """IMPL-EX's step control (see the module docstring for the units)."""

    SECTION: ClassVar[str] = "solver.implex"

    tolerance: float = setting(0.01, lo=0.0, hi=0.5, lo_open=True,
                               doc="out-of-balance a step may leave unmarked")
    target: float = setting(0.002, lo=0.0, hi=0.5, lo_open=True,
                            doc="the step length aims at this out-of-balance (<= tolerance)")
    grow: float = setting(2.0, lo=1.0, hi=10.0, doc="a step at most x this the last")
    min_step: float = setting(0.05, lo=0.0, hi=1.0, lo_open=True,
                              doc="x the control's first step: below it, a jump")
    max_growth: float = setting(50.0, lo=1.0, hi=1e6,
                                doc="a step at most this x the control's first")
    corrections: int = setting(3, lo=0, hi=100,
                               doc="secant iterations on the full law (a factorization "
                                   "each, unless corrections_matrix keeps the step's)")
    corrections_matrix: str = setting("iterate", choices=("iterate", "step", "anderson"),
                                      doc="the corrections' matrix: the iterate's (refactored), "
                                          "or the step's factorization kept (\"Corrections on "
                                          "the step's matrix\"), its iterations mixed "
                                          "(\"anderson\")")
    anderson_depth: int = setting(4, lo=1, hi=20,
                                  doc="corrections_matrix = \"anderson\": the earlier "
                                      "iterates mixed into each")
    correct_above: float = setting(0.003, lo=0.0, hi=0.5,
                                   doc="... where a step's out-of-balance is over this")
    correct_after_jump: bool = setting(False, doc="... also on a step after a marked one")
    feedback: float = setting(0.5, lo=0.0, hi=1.0,
                              doc="share of the last step's out-of-balance a step corrects")
    energy_tolerance: float = setting(0.002, lo=0.0, hi=1.0, lo_open=True,
                                      doc="a step's out-of-balance work, x the external work")
    min_stiffness: float = setting(3e-4, lo=0.0, hi=1.0,
                                   doc="x E0: a least facet stiffness of a step's matrix")
    diverged: float = setting(0.1, lo=0.0, hi=10.0, lo_open=True,
                              doc="out-of-balance at which a step takes a dynamic passage")
    stuck_steps: int = setting(0, lo=0, hi=10**6,
                               doc="> 0: or the n-th step in a row over the tolerance")
    passage_strain: float = setting(10.0, lo=0.0, hi=1e6, lo_open=True,
                                    doc="a passage's start: facet strain increments <= this "
                                        "x sigma_t / E0 along the failed step")
    extrapolate: bool = setting(True, doc="the branch taken at the extrapolated strains")
    extrapolate_growth: float = setting(1.0, lo=0.0, hi=10.0,
                                        doc="... with the growth of a point's increments, at "
                                            "most this x the first-order increment (0: off)")
    chord: bool = setting(False, doc="alternating points answer with their last chord "
                                     "(\"Chords for alternating points\")")
    softening_below: float = setting(0.9, lo=0.0, hi=1.0, lo_open=True,
                                     doc="the softening branch: past the peak and below this "
                                         "x it (a 2 % drop can be a dip before the peak)")
    softening_target: float = setting(0.008, lo=0.0, hi=0.5, lo_open=True,
                                      doc="the target on the softening branch")
    chord_after: int = setting(3, lo=0, hi=10**6,
                               doc="> 0: chords on the softening branch after this many "
                                   "marked steps in a row")
    corrections_first: bool = setting(True, doc="on the softening branch a step over the "
                                                "tolerance takes its corrections before any "
                                                "shortening (\"Corrections first\")")
    grow_corrected: float = setting(1.5, lo=1.0, hi=10.0,
                                    doc="the next step after one kept by its corrections: "
                                        "x at least this")
    mark_openings: bool = setting(True, doc="a step in which a cracked facet opens from "
                                            "compression and loses its shear is marked")
    opening_shear: float = setting(1.0, lo=0.0, unit="MPa",
                                   doc="... a committed |sigma_T| over this, after the step "
                                       "under 0.2 x it")
    balance: str = setting("dofs", choices=BALANCES,
                           doc="the out-of-balance measure: each DOF's residual, or the "
                               "cells' moments over their radii of gyration")
    softening_balance: str = setting("forces", choices=BALANCES,
                                     doc="... on the softening branch")

    def __post_init__(self):
        super().__post_init__()
        for key in ("target", "softening_target"):
            if getattr(self, key) > self.tolerance:
                raise CaseError(f"[{self.SECTION}] {key} = {getattr(self, key)}: must be <= "
                                f"tolerance = {self.tolerance}")

    def measure(self) -> str:
        """The out-of-balance measure as summary.json names it: one, or the first and the
        softening branch's after a semicolon."""
        if self.softening_balance == self.balance:
            return self.balance
        return f"{self.balance}; {self.softening_balance} on the softening branch"
