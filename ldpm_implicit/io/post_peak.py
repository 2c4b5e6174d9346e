"""Measures of a compression run's post-peak branch that a snap-back can neither turn negative
nor dominate (the power study, cases/power_study.py; docs/results.md).

Under lateral-expansion control the platen moves back in a snap-back, so the external work
past the peak (summary.json's ``post_peak_energy``) nets the elastic energy the specimen
gives back and can be negative. These measures avoid it:

- ``dissipated_to_20pct``: the energy dissipated in the facets from the peak to the first
  step at 20 % of it (N mm/mm): never negative, whatever the platen did;
- ``dissipated_to_lateral_x``: the same to the first step at which the lateral strain is
  ``x`` times its value at the peak (a fixed point of the lateral expansion that the control
  drives monotonically; NaN when the run stopped before);
- ``envelope_at_x``: the stress of the stiff-machine envelope (stress against the largest
  axial strain so far: what a displacement-controlled test records) at ``x`` times the peak
  strain, over the peak; past the run's end it is the end's stress (a run ends at 20 % of its
  peak, or on a plateau at the lateral-strain stop);
- ``envelope_mean_to_x``: the mean of that envelope from the peak strain to ``x`` times it,
  over the peak (the area under it to a fixed strain, over its rectangle).
"""

from __future__ import annotations

import numpy as np

from .study_outputs import stiff_machine_curve

LATERAL_MULTIPLE = 3.0      # dissipated_to_lateral_x: multiple of the lateral strain at the peak
ENVELOPE_MULTIPLES = (1.5, 2.0)


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def post_peak_measures(curve: dict[str, np.ndarray]) -> dict[str, float]:
    """The measures above from a run's curve.csv columns (axial_strain, axial_stress,
    lateral_strain, dissipated_energy); NaN for one the run did not reach."""
    strain = np.asarray(curve["axial_strain"], float)
    stress = np.asarray(curve["axial_stress"], float)
    lateral = np.abs(np.asarray(curve["lateral_strain"], float))
    dissipated = np.asarray(curve["dissipated_energy"], float)
    k = int(np.argmax(stress))
    peak, eps_p = stress[k], strain[k]
    out: dict[str, float] = {}
    end = _first((stress <= 0.2 * peak) & (np.arange(stress.size) > k))
    out["dissipated_to_20pct"] = (np.nan if end is None
                                  else float(dissipated[end] - dissipated[k]))
    at = _first((lateral >= LATERAL_MULTIPLE * lateral[k]) & (np.arange(stress.size) > k))
    out[f"dissipated_to_lateral_{LATERAL_MULTIPLE:g}"] = (
        np.nan if at is None else float(dissipated[at] - dissipated[k]))
    reach, env = stiff_machine_curve(strain, stress)
    for x in ENVELOPE_MULTIPLES:
        target = x * eps_p
        out[f"envelope_at_{x:g}"] = float(np.interp(target, reach, env) / peak)
        grid = np.linspace(eps_p, target, 201)
        out[f"envelope_mean_to_{x:g}"] = float(np.interp(grid, reach, env).mean() / peak)
    return out
