"""Plane geometry: rectangles, hulls, distance outside a polygon."""

import math

import numpy as np
import pytest

from ismpc_core.geometry import convex_hull, polygon_violation, rectangle_corners


def test_rectangle_corners_are_rotated_about_the_centre():
    c = rectangle_corners((1.0, 2.0), math.pi / 2, (0.2, 0.1))
    assert np.allclose(c.mean(axis=0), (1.0, 2.0))
    # the long side (0.4) now points along y
    assert np.ptp(c[:, 1]) == pytest.approx(0.4)
    assert np.ptp(c[:, 0]) == pytest.approx(0.2)


def test_hull_of_two_feet_and_distances():
    feet = np.vstack([rectangle_corners((0.0, 0.05), 0.0, (0.08, 0.044)),
                      rectangle_corners((0.05, -0.05), 0.0, (0.08, 0.044))])
    hull = convex_hull(feet)
    assert len(hull) == 6                                  # two corners are inside
    assert polygon_violation((0.02, 0.0), hull) == 0.0     # between the feet
    assert polygon_violation((0.0, 0.2), hull) == pytest.approx(0.2 - 0.094)
    assert polygon_violation((0.3, -0.05), hull) == pytest.approx(0.3 - 0.13)


def test_hull_is_counter_clockwise_without_interior_points():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 2))
    hull = convex_hull(points)
    area = 0.5 * sum(hull[i - 1, 0] * hull[i, 1] - hull[i, 0] * hull[i - 1, 1]
                     for i in range(len(hull)))
    assert area > 0
    assert all(polygon_violation(p, hull) < 1e-12 for p in points)
