"""The power study's post-peak measures (io/post_peak.py) on a curve made by hand: a peak,
a snap-back in which the axial strain falls back, and a tail to 20 % of the peak."""

import numpy as np
import pytest

from ldpm_implicit.io.post_peak import post_peak_measures

# step:          0    1    2    3    4    5    6    7
STRAIN = np.array([0.0, 1.0, 2.0, 1.8, 2.4, 3.0, 3.5, 4.0]) * 1e-3
STRESS = np.array([0.0, 8.0, 10.0, 7.0, 6.0, 4.0, 2.0, 1.0])
LATERAL = -np.array([0.0, 0.2, 0.5, 0.9, 1.2, 1.6, 2.0, 2.5]) * 1e-3
DISSIPATED = np.array([0.0, 0.0, 1.0, 5.0, 6.0, 9.0, 12.0, 13.0])
CURVE = {"axial_strain": STRAIN, "axial_stress": STRESS, "lateral_strain": LATERAL,
         "dissipated_energy": DISSIPATED}


def test_dissipation_is_counted_from_the_peak_to_the_first_step_at_20_percent():
    m = post_peak_measures(CURVE)
    assert m["dissipated_to_20pct"] == pytest.approx(12.0 - 1.0)      # step 6: 2.0 <= 0.2 x 10
    # 3 x the peak's lateral strain (1.5e-3) is first reached at step 5
    assert m["dissipated_to_lateral_3"] == pytest.approx(9.0 - 1.0)


def test_the_envelope_drops_at_the_snap_back_and_holds_the_end_past_it():
    m = post_peak_measures(CURVE)
    # at 1.5 x the peak strain (3.0e-3) the envelope is step 5's 4.0 MPa (the snap-back at
    # 1.8e-3 lies under the reach 2.0e-3 and is not on it)
    assert m["envelope_at_1.5"] == pytest.approx(0.4)
    # at 2 x (4.0e-3): the last step, 1.0 MPa
    assert m["envelope_at_2"] == pytest.approx(0.1)
    # its mean over 2.0e-3 ... 3.0e-3: at the reach 2.0e-3 the envelope holds the snap-back's
    # last stress (7.0: a stiff test's drop), then (2.4e-3, 6.0) and (3.0e-3, 4.0)
    grid = np.linspace(2.0, 3.0, 201)
    expect = np.interp(grid, [2.0, 2.4, 3.0], [7.0, 6.0, 4.0]).mean() / 10.0
    assert m["envelope_mean_to_1.5"] == pytest.approx(expect)


def test_a_run_that_never_reaches_20_percent_has_no_dissipation_to_it():
    short = {k: v[:5] for k, v in CURVE.items()}
    m = post_peak_measures(short)
    assert np.isnan(m["dissipated_to_20pct"]) and np.isnan(m["dissipated_to_lateral_3"])
    # past its end the envelope holds the end's stress (6.0 MPa at 2.4e-3)
    assert m["envelope_at_2"] == pytest.approx(0.6)
