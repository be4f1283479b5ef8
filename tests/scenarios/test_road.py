"""Reference paths, roads and the sub-lane index."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from preempt_base import InvalidInputError
from scenarios import SUB_LANE_WIDTH_M, PathSegment, ReferencePath, Road

CURVED = ReferencePath([(30.0, 0.0), (40.0, 0.02), (25.0, -0.05), (30.0, 0.0)], (1.0, 2.0), 0.3)
STRAIGHT = ReferencePath.straight(100.0, (3.0, -4.0), -0.7)


@pytest.mark.parametrize("path", [CURVED, STRAIGHT], ids=["curved", "straight"])
def test_positions_match_an_independent_integration_of_the_heading(path):
    # Reference: integrate x' = cos(h), y' = sin(h), h' = kappa(s) numerically.
    def rhs(s, z):
        return [math.cos(z[2]), math.sin(z[2]), float(path.curvature(s))]

    s_eval = np.linspace(0.0, path.length_m, 57)
    sol = solve_ivp(
        rhs,
        (0.0, path.length_m),
        [*path.start_xy_m, path.start_heading_rad],
        t_eval=s_eval,
        rtol=1e-10,
        atol=1e-10,
        max_step=0.5,
    )
    x, y = path.point(s_eval)
    np.testing.assert_allclose(x, sol.y[0], atol=1e-6)
    np.testing.assert_allclose(y, sol.y[1], atol=1e-6)
    np.testing.assert_allclose(path.heading(s_eval), sol.y[2], atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(s=st.floats(-20.0, 145.0), d=st.floats(-6.0, 6.0), straight=st.booleans(), as_array=st.booleans())
def test_to_frenet_inverts_to_cartesian(s, d, straight, as_array):
    # |d| stays below the smallest radius (20 m), where the projection is unique.
    path = STRAIGHT if straight else CURVED
    x, y = path.to_cartesian(s, d)
    if as_array:
        x, y = np.array([x, x]), np.array([y, y])
    s2, d2 = path.to_frenet(x, y)
    np.testing.assert_allclose(s2, s, atol=1e-7)
    np.testing.assert_allclose(d2, d, atol=1e-7)


def test_vectorised_and_scalar_evaluation_agree():
    s = np.linspace(-10.0, 140.0, 31)
    d = np.linspace(-3.0, 3.0, 31)
    xv, yv = CURVED.to_cartesian(s, d)
    for i in range(len(s)):
        xs, ys = CURVED.to_cartesian(float(s[i]), float(d[i]))
        assert (float(xs), float(ys)) == pytest.approx((xv[i], yv[i]), abs=1e-12)
        assert float(CURVED.heading(float(s[i]))) == pytest.approx(CURVED.heading(s)[i], abs=1e-12)
        assert float(CURVED.curvature(float(s[i]))) == CURVED.curvature(s)[i]


def test_curvature_is_piecewise_constant_and_zero_outside():
    np.testing.assert_array_equal(
        CURVED.curvature([-1.0, 10.0, 40.0, 80.0, 110.0, 200.0]), [0.0, 0.0, 0.02, -0.05, 0.0, 0.0]
    )
    assert CURVED.length_m == pytest.approx(125.0)
    assert STRAIGHT.is_straight and not CURVED.is_straight
    assert ReferencePath([(10.0, 0.0), (5.0, 0.0)]).is_straight


def test_straight_frenet_of_left_offset_is_positive():
    x, y = STRAIGHT.to_cartesian(50.0, 1.5)
    s, d = STRAIGHT.to_frenet(float(x), float(y))
    assert (float(s), float(d)) == pytest.approx((50.0, 1.5))


def test_mirrored_path_mirrors_points():
    m = CURVED.mirrored()
    s = np.linspace(0.0, 120.0, 13)
    x, y = CURVED.to_cartesian(s, 1.0)
    xm, ym = m.to_cartesian(s, -1.0)
    np.testing.assert_allclose(xm, x, atol=1e-12)
    np.testing.assert_allclose(ym, -y, atol=1e-12)


def test_road_edges_and_sub_lanes():
    road = Road(STRAIGHT)
    assert road.right_edge_d_m == -1.75
    assert road.left_edge_d_m == 5.25
    assert road.own_lane_left_d_m == 1.75
    assert road.lane_center_d_m(1) == 3.5
    np.testing.assert_array_equal(
        road.sub_lane([-1.75, -1.75 + SUB_LANE_WIDTH_M * 1.5, 0.0, -2.0]), [0, 1, 8, -2]
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lane_width_m": 0.5}, "lane_width_m"),
        ({"n_lanes": 0}, "n_lanes"),
        ({"traffic": "two-way"}, "traffic"),
        ({"traffic": "bi", "n_lanes": 1}, "two-way"),
        ({"speed_limit_mps": -1.0}, "speed_limit_mps"),
    ],
)
def test_bad_roads_raise(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Road(STRAIGHT, **kwargs)


@pytest.mark.parametrize(
    ("segments", "match"),
    [
        ([], "at least one segment"),
        ([(0.0, 0.0)], "length_m"),
        ([(10.0, 2.0)], "curvature_1pm"),
        ([(float("nan"), 0.0)], "length_m"),
    ],
)
def test_bad_paths_raise(segments, match):
    with pytest.raises(InvalidInputError, match=match):
        ReferencePath(segments)


def test_path_segment_accepts_objects_and_pairs_alike():
    assert ReferencePath([PathSegment(10.0, 0.01)]) == ReferencePath([(10.0, 0.01)])


@settings(max_examples=40, deadline=None)
@given(radius=st.floats(8.0, 500.0), turn=st.floats(0.05, 1.2), left=st.booleans(), n=st.integers(4, 40),
       heading=st.floats(-3.0, 3.0), straight_m=st.floats(1.0, 60.0))
def test_polyline_path_through_a_straight_then_an_arc(radius, turn, left, n, heading, straight_m):
    # Independent reference: a straight run then a circular arc, sampled as a lanelet would be.
    a = np.linspace(0.0, turn, n)
    sign = 1.0 if left else -1.0
    arc_local = np.column_stack([radius * np.sin(a), sign * radius * (1.0 - np.cos(a))])
    line = np.column_stack([np.linspace(-straight_m, 0.0, 5), np.zeros(5)])
    local = np.vstack([line[:-1], arc_local])
    c, s = math.cos(heading), math.sin(heading)
    pts = local @ np.array([[c, s], [-s, c]])
    path = ReferencePath.from_polyline(pts)
    # Through every vertex, in order.
    s_v, d_v = path.to_frenet(pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(d_v, 0.0, atol=1e-6)
    assert np.all(np.diff(s_v) > 0)
    # Only the span at the straight-to-arc junction (where the polyline's curvature jumps) is
    # approximate; the length of the whole path stays within 0.1 %.
    assert path.length_m == pytest.approx(straight_m + radius * turn, rel=1e-3)
    # Past that span the arc is reproduced exactly.
    spacing = radius * turn / (n - 1)
    tail = np.linspace(path.length_m - radius * turn + spacing + 1e-3, path.length_m - 1e-3, 20)
    np.testing.assert_allclose(path.curvature(tail), sign / radius, atol=1e-6)


def test_polyline_rejects_what_a_car_cannot_follow():
    with pytest.raises(InvalidInputError, match="at least two vertices"):
        ReferencePath.from_polyline([[0.0, 0.0], [0.001, 0.0]])
    with pytest.raises(InvalidInputError, match="radius"):
        ReferencePath.from_polyline([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [20.3, 0.3], [20.0, 0.6]])
