"""Smooth reference paths from jagged centre lines, against shapely's distances and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from scenarios.centre_line import MAX_CURVATURE_STEP_1PM, centre_line_path, smooth_reference_path


def _hausdorff(path, polyline: np.ndarray) -> float:
    """Independent measure: the largest shapely distance from the path's points to the polyline
    and from the polyline's points (every 0.1 m) to the path."""
    xy = np.column_stack(path.point(np.linspace(0.0, path.length_m, 2000)))
    line, on_path = shapely.LineString(polyline), shapely.LineString(xy)
    dense = shapely.get_coordinates(shapely.segmentize(line, 0.1))
    return float(max(shapely.distance(shapely.points(xy), line).max(),
                     shapely.distance(shapely.points(dense), on_path).max()))


def _polyline(curved: bool, radius: float, angle: float, n: int) -> np.ndarray:
    if not curved:
        return np.column_stack([np.linspace(0.0, 120.0, n), np.zeros(n)])
    a = np.linspace(0.0, angle, n)
    return np.column_stack([radius * np.sin(a), radius * (1.0 - np.cos(a))])


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(curved=st.booleans(), radius=st.floats(20.0, 300.0), angle=st.floats(0.2, 1.5),
       n=st.integers(12, 60), jitter=st.floats(0.0, 0.1), seed=st.integers(0, 2**16))
# A long clean arc: pieces merged by curvature alone once drifted 0.13 m off the spline.
@example(curved=True, radius=216.0, angle=1.0, n=33, jitter=0.0, seed=0)
# Chords 15.7 m long on a 235 m arc: an earlier cut of the pieces strayed 0.32 m from them.
@example(curved=True, radius=235.0, angle=1.0, n=16, jitter=0.0, seed=0)
def test_jittered_polyline_gives_a_path_within_the_bound_with_continuous_bounded_curvature(
        curved, radius, angle, n, jitter, seed):
    true = _polyline(curved, radius, angle, n)
    jagged = true + np.random.default_rng(seed).uniform(-jitter, jitter, true.shape)
    result = smooth_reference_path(jagged, max_deviation_m=0.25, min_radius_m=5.0)
    k = result.path._k
    assert _hausdorff(result.path, jagged) <= 0.25 + 1e-6
    assert result.max_deviation_m == pytest.approx(_hausdorff(result.path, jagged), abs=0.01)
    assert np.abs(k).max() <= 1.0 / 5.0
    # Continuous up to the pieces: neighbouring pieces differ by less than the stated step.
    assert k.size == 1 or np.abs(np.diff(k)).max() <= MAX_CURVATURE_STEP_1PM
    # Within the bound of a jittered curve, the curvature stays near the true one.
    assert np.abs(k).max() <= (1.0 / radius if curved else 0.0) + 0.05


@pytest.mark.parametrize(("radius", "angle"), [(25.0, 2.0), (60.0, 1.2)])
def test_a_clean_arc_keeps_the_exact_path_through_its_vertices(radius, angle):
    arc = _polyline(True, radius, angle, 60)
    result = centre_line_path(arc, min_radius_m=2.0)
    assert result.max_deviation_m == 0.0
    assert result.path.length_m == pytest.approx(radius * angle, rel=1e-4)
    np.testing.assert_allclose(result.path._k, 1.0 / radius, rtol=1e-3)


def test_a_kinked_corner_is_smoothed_instead_of_followed_through_every_vertex():
    # Two straights meeting at 30 degrees with a vertex 0.15 m off the corner (like lanelets
    # joined in a real town): the biarcs through every vertex swerve out and back.
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    corner = np.array([[0.0, 0.0], [10.0, 0.0], [19.5, 0.0], [20.2, -0.15], [20 + 5 * c, 5 * s],
                       [20 + 10 * c, 10 * s], [20 + 20 * c, 20 * s]])
    from scenarios import ReferencePath

    exact = ReferencePath.from_polyline(corner)._k
    assert exact.min() < 0.0 < exact.max() and np.abs(np.diff(exact)).max() > MAX_CURVATURE_STEP_1PM
    result = centre_line_path(corner, max_deviation_m=0.25, min_radius_m=2.0)
    assert _hausdorff(result.path, corner) <= 0.25 + 1e-6
    assert result.min_radius_m >= 2.0 and result.max_deviation_m > 0.0  # smoothed, not exact
    assert np.abs(np.diff(result.path._k)).max() <= MAX_CURVATURE_STEP_1PM
    # Closed form: the path turns by the corner's 30 degrees.
    end = float(result.path.heading(result.path.length_m))
    assert end - result.path.start_heading_rad == pytest.approx(math.pi / 6, abs=1e-3)


def test_a_hairpin_no_path_within_the_bound_can_drive_is_refused():
    hairpin = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [20.3, 0.3], [20.0, 0.6], [10.0, 0.6]])
    with pytest.raises(InvalidInputError, match=r"no path within 0.25 m .* 2 m: .*needs a radius of"):
        centre_line_path(hairpin, max_deviation_m=0.25, min_radius_m=2.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"points_xy_m": np.zeros((1, 2))}, "two vertices"),
    ({"points_xy_m": np.array([[0.0, 0.0], [math.nan, 1.0]])}, "finite"),
    ({"points_xy_m": np.array([[0.0, 0.0], [1.0, 0.0]]), "max_deviation_m": 0.0}, "max_deviation_m"),
    ({"points_xy_m": np.array([[0.0, 0.0], [1.0, 0.0]]), "min_radius_m": 0.5}, "min_radius_m"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        smooth_reference_path(**kwargs)
