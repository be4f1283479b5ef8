"""The visible area against the world's own line of sight, segment tests and a closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from scenarios import World, study_scenario, visible_area

RANGE_M = 40.0


def _seen_by_segments(eye: tuple[float, float], occluders: list[shapely.Geometry], points: np.ndarray
                      ) -> np.ndarray:
    """The reference: a point is seen when the segment from the eye meets no occluder."""
    lines = shapely.linestrings(np.stack([np.broadcast_to(eye, points.shape), points], axis=1))
    return ~np.any(shapely.intersects(lines[:, None], np.array(occluders, dtype=object)[None, :]), axis=1)


def _away_from_edges(area: shapely.Geometry, occluders: list[shapely.Geometry], eye: tuple[float, float],
                     points: np.ndarray, margin_m: float = 1e-6) -> np.ndarray:
    """Points the comparison can decide: off every boundary and inside the disc's polygon."""
    boundary = shapely.union_all([area.boundary, *[o.boundary for o in occluders]])
    far = shapely.distance(boundary, shapely.points(points)) > margin_m
    inside = np.linalg.norm(points - np.asarray(eye), axis=1) < RANGE_M * math.cos(math.pi / 64) - margin_m
    return far & inside


boxes = st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(0.3, 12), st.floats(0.3, 6),
                  st.floats(0, math.pi))


@settings(max_examples=60, deadline=None)
@given(st.lists(boxes, min_size=1, max_size=4), st.integers(0, 2**31 - 1))
def test_the_area_is_what_no_segment_from_the_eye_is_blocked_to(shapes, seed):
    eye = (0.0, 0.0)
    occluders = [shapely.affinity.rotate(shapely.box(x - 0.5 * w, y - 0.5 * h, x + 0.5 * w, y + 0.5 * h),
                                         a, use_radians=True) for x, y, w, h, a in shapes]
    # A bent outline (a hazard along a curve) is not convex: one of them is an L.
    occluders.append(shapely.Polygon([(8, -20), (14, -20), (14, -14), (10, -14), (10, -8), (8, -8)]))
    occluders = [o for o in occluders if not o.contains(shapely.Point(eye))]
    area = visible_area(eye, occluders, RANGE_M, quad_segs=16)
    points = np.random.default_rng(seed).uniform(-RANGE_M, RANGE_M, (400, 2))
    keep = _away_from_edges(area, occluders, eye, points)
    expected = _seen_by_segments(eye, occluders, points[keep])
    got = shapely.contains_xy(area, points[keep, 0], points[keep, 1])
    assert np.array_equal(got, expected)


@pytest.mark.parametrize(("distance_m", "half_width_m"), [(5.0, 1.0), (10.0, 4.0), (20.0, 0.5)])
def test_a_thin_wall_hides_a_sector_minus_a_triangle(distance_m, half_width_m):
    # Closed form: a wall across the view at distance a, half width w, hides (within the range R)
    # the sector of angle 2 atan(w / a) minus the triangle eye-wall, a * w.
    wall = shapely.box(distance_m, -half_width_m, distance_m + 1e-4, half_width_m)
    area = visible_area((0.0, 0.0), [wall], RANGE_M, quad_segs=256)
    disc = shapely.Point(0.0, 0.0).buffer(RANGE_M, quad_segs=256).area
    theta = 2.0 * math.atan(half_width_m / distance_m)
    hidden = 0.5 * theta * RANGE_M**2 - distance_m * half_width_m
    assert disc - area.area == pytest.approx(hidden, rel=2e-3)


def test_without_occluders_the_area_is_the_disc_and_inside_one_it_is_empty():
    disc = visible_area((3.0, 4.0), [], 10.0, quad_segs=256)
    assert disc.area == pytest.approx(math.pi * 100.0, rel=1e-4)
    assert visible_area((0.0, 0.0), [shapely.box(-1, -1, 1, 1)], 10.0).is_empty
    far = shapely.box(50, 50, 60, 60)  # beyond the range: hides nothing
    assert visible_area((0.0, 0.0), [far], 10.0).equals(visible_area((0.0, 0.0), [], 10.0))


def test_a_wall_longer_than_the_range_leaves_no_fold():
    # Its far ends lie well beyond the range: the shadow still covers everything behind it.
    wall = shapely.box(5.0, -500.0, 6.0, 500.0)
    area = visible_area((0.0, 0.0), [wall], RANGE_M)
    assert area.bounds[2] == pytest.approx(5.0)


def test_the_worlds_area_matches_its_line_of_sight_behind_the_van():
    spec = study_scenario("van-near-bi")
    world = World(spec, seed=0)
    path = spec.road.reference_path
    ego = np.array([*path.to_cartesian(85.0, 0.0), float(path.heading(85.0)), 8.0, 0.0])
    area = world.visible_area(ego, RANGE_M)
    eye = world.eye_xy(ego)
    points = np.asarray(eye) + np.random.default_rng(1).uniform(-RANGE_M, RANGE_M, (3000, 2))
    occluders = list(world.hazard_polygons) + [world.oncoming_footprint(i) for i in range(len(spec.oncoming))]
    keep = _away_from_edges(area, occluders, eye, points)
    seen = world.line_of_sight(eye, points[keep])
    assert (~seen).sum() > 20  # the van hides some of the kerb ahead
    assert np.array_equal(shapely.contains_xy(area, points[keep, 0], points[keep, 1]), seen)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"range_m": 0.0}, r"range_m must lie in \(0, 10000\]"),
    ({"range_m": math.nan}, "range_m"),
    ({"quad_segs": 0}, r"quad_segs must be an integer in \[1, 256\], got 0"),
    ({"eye_xy": (math.inf, 0.0)}, "eye_xy must be two finite coordinates"),
    ({"occluders": [shapely.LineString([(0, 1), (1, 1)])]}, "occluders must be polygons, got LineString"),
])
def test_bad_arguments_say_what_is_allowed(kwargs, message):
    arguments = {"eye_xy": (0.0, 0.0), "occluders": [], "range_m": 10.0, **kwargs}
    with pytest.raises(InvalidInputError, match=message):
        visible_area(**arguments)
