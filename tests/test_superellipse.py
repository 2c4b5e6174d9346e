"""Eq (1), (4), (11)-(12): area, orientation convention, inside test, bounding box."""

import numpy as np
import pytest

from ldpm_implicit.geometry import superellipse as se


def polygon_area(p):
    x, y = p[..., 0], p[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y, axis=-1))


@pytest.mark.parametrize("m", [1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0])
@pytest.mark.parametrize("elongation", [1.0, 2.0, 3.0])
def test_eq4_area_matches_fine_polygon(m, elongation):
    a = 2.0
    pts = se.local_boundary(a, a * elongation, m, 40000)
    exact = se.area(a, a * elongation, m)
    assert abs(polygon_area(pts)[0] / exact - 1.0) < 1e-4


def test_eq4_ellipse_is_pi_ab_and_radius_inverts():
    assert np.isclose(se.area(2.0, 3.0, 2.0), np.pi * 6.0)
    a = se.minor_radius_from_area(np.array([10.0, 50.0]), np.array([1.0, 3.0]), np.array([2, 8]))
    assert np.allclose(se.area(a, a * np.array([1.0, 3.0]), np.array([2, 8])), [10.0, 50.0])


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.2, 2.5])
def test_major_axis_points_along_angle(angle):
    pts = se.boundary(5.0, -1.0, 1.0, 3.0, 2.0, angle, 2000)[0]
    d = pts - [5.0, -1.0]
    far = d[np.argmax(np.hypot(d[:, 0], d[:, 1]))]
    # the farthest point is along +/- the major axis
    assert abs(abs(np.cos(np.arctan2(far[1], far[0]) - angle)) - 1.0) < 1e-4


def test_implicit_form_inside_and_outside():
    x0, y0, a, b, m, ang = 1.0, 2.0, 1.0, 2.0, 4.0, 0.7
    axis = np.array([np.cos(ang), np.sin(ang)])
    pts = np.array([[x0, y0], [x0, y0] + 1.99 * axis, [x0, y0] + 2.01 * axis,
                    [x0, y0] + 1.01 * np.array([-axis[1], axis[0]])])
    f = se.implicit(pts, x0, y0, a, b, m, ang)
    assert f[0] == 0 and f[1] < 1 < f[2] and f[3] > 1
    assert np.array_equal(se.inside(pts, x0, y0, a, b, m, ang), f <= 1)
    boundary = se.boundary(x0, y0, a, b, m, ang, 100)[0]
    assert np.allclose(se.implicit(boundary, x0, y0, a, b, m, ang), 1.0, atol=1e-9)


@pytest.mark.parametrize("m", [1.0, 2.0, 8.0])
def test_half_extents_are_the_exact_bounding_box(m):
    angles = np.linspace(0, np.pi, 7)
    hx, hy = se.half_extents(1.0, 2.5, m, angles)
    pts = se.boundary(np.zeros(7), np.zeros(7), np.ones(7), np.full(7, 2.5), np.full(7, m),
                      angles, 20000)
    assert np.allclose(hx, np.abs(pts[..., 0]).max(axis=1), rtol=1e-4)
    assert np.allclose(hy, np.abs(pts[..., 1]).max(axis=1), rtol=1e-4)
    assert np.all(hx >= np.abs(pts[..., 0]).max(axis=1) - 1e-12)
