"""Episode metrics on hand-made trajectories."""

import math

import numpy as np
import pytest

from mcdwa.experiments.metrics import (
    mean_jerk,
    min_edge_clearance,
    path_curvature,
    path_curvature_eq12,
    resample_by_arc_length,
)
from mcdwa.geometry import path_length

pytestmark = pytest.mark.usefixtures("each_backend")  # every installed compute backend


def test_path_length():
    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 6.0]])) == pytest.approx(7.0)
    assert path_length(np.array([[1.0, 1.0]])) == 0.0
    assert path_length(np.zeros((0, 2))) == 0.0


def test_curvature_of_a_sampled_circle():
    radius, n = 2.0, 360
    angles = np.linspace(0.0, 2 * math.pi, n + 1)  # n chords, closed
    circle = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    # turning (n - 1) * 2π/n over length n * 2R sin(π/n): exactly this, and ≈ 1/R
    exact = (n - 1) * 2 * math.pi / n / (n * 2 * radius * math.sin(math.pi / n))
    assert path_curvature(circle) == pytest.approx(exact, rel=1e-9)
    assert path_curvature(circle) == pytest.approx(1 / radius, rel=5e-3)


def test_curvature_straight_line_is_zero():
    line = np.stack([np.linspace(0, 5, 11), np.linspace(0, 2, 11)], axis=1)
    assert path_curvature(line) == pytest.approx(0.0, abs=1e-12)


def test_curvature_l_shape():
    # one 90° turn over PL = 4 m -> (π/2) / 4
    ell = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]], dtype=float)
    assert path_curvature(ell) == pytest.approx((math.pi / 2) / 4)


def test_curvature_skips_standing_still_and_wraps():
    # standing samples (< 1 mm steps) carry no direction: still one 90° turn, PL = 2
    ell = np.array([[0, 0], [1, 0], [1, 0], [1.0005, 0], [1.0005, 1]], dtype=float)
    assert path_curvature(ell) == pytest.approx((math.pi / 2) / 2.0005)
    # heading +170° then -170°: the wrapped change is 20°, not 340°
    a, b = math.radians(170), math.radians(-170)
    zig = np.array([[0, 0], [math.cos(a), math.sin(a)],
                    [math.cos(a) + math.cos(b), math.sin(a) + math.sin(b)]])
    assert path_curvature(zig) == pytest.approx(math.radians(20) / 2)
    assert path_curvature(np.array([[0.0, 0.0], [1.0, 0.0]])) == 0.0  # one segment


def test_pc_eq12_is_eq_12_on_the_executed_points():
    # (0,0) (1,0) (2,1): |1 - 0 + 0| / (1² + 0² + 1e-4)
    bend = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]])
    assert path_curvature_eq12(bend) == pytest.approx(1 / (1 + 1e-4), rel=1e-12)
    assert path_curvature_eq12(bend, eps=0.0) == pytest.approx(1.0)
    # two terms: |1 - 0 + 0| / (1 + ε) and |1 - 2 + 0| / (1 + 1 + ε), mean of the two
    more = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [3.0, 1.0]])
    assert path_curvature_eq12(more) == pytest.approx((1 / (1 + 1e-4) + 1 / (2 + 1e-4)) / 2)
    assert path_curvature_eq12(bend[:2]) == 0.0  # fewer than three points


def test_pc_eq12_reads_y_only_and_the_speed_profile():
    # the same bend turned by 90°: y = 0, 1, 2 has no second difference
    turned = np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 2.0]])
    assert path_curvature_eq12(turned) == 0.0 and path_curvature(turned) > 0
    # a straight line along y, speeding up (steps 0.01 then 0.02 m): 0.01 / (1e-4 + 1e-4)
    faster = np.array([[0.0, 0.0], [0.0, 0.01], [0.0, 0.03]])
    assert path_curvature_eq12(faster) == pytest.approx(50.0)
    assert path_curvature(faster) == 0.0
    # resampled at equal arc length the same line has no second difference left
    assert path_curvature_eq12(faster, spacing=0.005) == pytest.approx(0.0, abs=1e-9)


def test_resample_by_arc_length():
    ell = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # a repeated point
    np.testing.assert_allclose(resample_by_arc_length(ell, 0.5),
                               [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1]], atol=1e-12)
    np.testing.assert_allclose(resample_by_arc_length(ell, 0.8), [[0, 0], [0.8, 0], [1, 0.6]],
                               atol=1e-12)
    with pytest.raises(ValueError, match="spacing"):
        resample_by_arc_length(ell, 0.0)


def test_mean_jerk():
    # second differences of [0, 0, 1, 1] are [1, -1] -> mean 1 / 0.1² = 100
    assert mean_jerk(np.array([0.0, 0.0, 1.0, 1.0]), 0.1) == pytest.approx(100.0)
    # a constant ramp has no jerk
    assert mean_jerk(np.array([0.0, 0.1, 0.2, 0.3]), 0.1) == pytest.approx(0.0, abs=1e-9)
    assert mean_jerk(np.array([0.0, 1.0]), 0.1) == 0.0


def test_min_edge_clearance_static(open_grid):
    # (2, 5) is 2 m from the left edge; minus the 0.4 m robot radius
    positions = np.array([[5.0, 5.0], [2.0, 5.0]])
    assert min_edge_clearance(positions, open_grid, 0.4) == pytest.approx(1.6)


def test_min_edge_clearance_moving_obstacle_at_matched_instants(open_grid):
    positions = np.array([[5.0, 5.0], [5.5, 5.0]])
    obstacle = np.array([[[6.5, 5.0]], [[7.0, 5.0]]])  # (T, J, 2)
    radii = np.array([0.3])
    # matched instants: gaps 1.5 and 1.5 -> 1.5 - 0.3 - 0.4 = 0.8 (swapped instants would
    # give gaps 2.0 and 1.0 -> 0.3)
    got = min_edge_clearance(positions, open_grid, 0.4, obstacle, radii)
    assert got == pytest.approx(0.8)
    closer = np.array([[[6.0, 5.0]], [[6.2, 5.0]]])  # gaps 1.0, 0.7 -> 0.7 - 0.7 = 0
    assert min_edge_clearance(positions, open_grid, 0.4, closer, radii) == pytest.approx(0.0)
    overlap = np.array([[[5.2, 5.0]], [[9.0, 9.0]]])  # contact is reported as 0, not negative
    assert min_edge_clearance(positions, open_grid, 0.4, overlap, radii) == 0.0
    none = np.zeros((2, 0, 2))
    assert min_edge_clearance(positions, open_grid, 0.4, none, np.zeros(0)) == pytest.approx(
        4.1)  # (5.5, 5) is 4.5 m from x = 10
