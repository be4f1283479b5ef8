"""Lane widths along the road: the profile, the road's edges, where they matter, and its sources."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints.context import ConstraintContext, RoadLayout
from constraints.road_rules import OwnLaneAllowanceGenerator, RoadLimitsGenerator
from preempt_base import InvalidInputError
from scenarios import LaneWidthProfile, ReferencePath, Road, ScenarioSpec, World, scenario_from_dict
from vehicle import VehicleParams


def tapered_bounds(centre: np.ndarray, widths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right bounds ``widths / 2`` either side of a centre polyline (a symmetric taper)."""
    d = np.gradient(centre, axis=0)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    half = 0.5 * widths[:, None]
    return centre + half * normal, centre - half * normal


def taper(s: np.ndarray) -> np.ndarray:
    """3.5 m for 30 m, narrowing linearly to 2.5 m over the next 40 m, then 2.5 m."""
    return np.interp(s, [0.0, 30.0, 70.0, 200.0], [3.5, 3.5, 2.5, 2.5])


def straight_taper() -> tuple[ReferencePath, np.ndarray, np.ndarray]:
    x = np.linspace(0.0, 120.0, 121)
    left, right = tapered_bounds(np.column_stack([x, np.zeros_like(x)]), taper(x))
    return ReferencePath.straight(120.0), left, right


def arc_taper(radius: float = 40.0, angle: float = 1.5) -> tuple[ReferencePath, np.ndarray, np.ndarray]:
    a = np.linspace(0.0, angle, 181)
    centre = np.column_stack([radius * np.sin(a), radius * (1.0 - np.cos(a))])
    left, right = tapered_bounds(centre, taper(radius * a))
    return ReferencePath([(radius * angle, 1.0 / radius)]), left, right


# --- the profile itself ---------------------------------------------------------------------

@pytest.mark.parametrize("s_m,width_m,match", [
    ((0.0, 10.0), (3.5,), "as many widths as knots"),
    ((), (), "at least one"),
    ((0.0, 0.0), (3.5, 3.0), "strictly increasing"),
    ((0.0, 10.0), (3.5, 0.5), r"width_m\[1\] is 0.5 m at s = 10 m"),
    ((0.0, math.nan), (3.5, 3.0), "finite"),
])
def test_bad_profiles_say_what_is_wrong(s_m, width_m, match):
    with pytest.raises(InvalidInputError, match=match):
        LaneWidthProfile(s_m, width_m)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1.0, 10.0), min_size=2, max_size=8), st.floats(-50.0, 250.0))
def test_profile_is_linear_between_knots_and_constant_outside(widths, s):
    knots = tuple(25.0 * np.arange(len(widths)))
    profile = LaneWidthProfile(knots, tuple(widths))
    w = float(profile.width_at(s))
    if s <= knots[0]:
        assert w == widths[0]
    elif s >= knots[-1]:
        assert w == widths[-1]
    else:  # on the chord between the two knots around s
        i = int(s // 25.0)
        t = (s - knots[i]) / 25.0
        assert w == pytest.approx((1 - t) * widths[i] + t * widths[i + 1], abs=1e-9)
    assert profile.min_width_m <= w <= max(widths)


@settings(max_examples=30, deadline=None)
@given(st.floats(1.01, 10.0), st.integers(1, 4), st.lists(st.floats(-20.0, 300.0), min_size=1, max_size=10))
def test_a_road_without_a_profile_has_the_constant_edges_of_before(width, n_lanes, s):
    road = Road(ReferencePath.straight(200.0), lane_width_m=width, n_lanes=n_lanes)
    s = np.asarray(s)
    # Bit for bit the floats the study's road has always used.
    assert np.all(road.right_edge_at(s) == road.right_edge_d_m)
    assert np.all(road.left_edge_at(s) == road.left_edge_d_m)
    assert np.all(road.own_lane_left_at(s) == road.own_lane_left_d_m)
    assert np.all(road.lane_width_at(s) == width) and road.width_knots(0.0, 200.0).size == 0
    # A constant profile gives the same edges.
    same = Road(road.reference_path, lane_width_m=width, n_lanes=n_lanes,
                lane_width_profile=LaneWidthProfile.constant(width))
    np.testing.assert_allclose(same.left_edge_at(s), road.left_edge_d_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(same.right_edge_at(s), road.right_edge_d_m, rtol=0, atol=1e-12)


# --- measured from bounds, against shapely ---------------------------------------------------

@pytest.mark.parametrize("make", [straight_taper, arc_taper], ids=["straight", "arc"])
def test_profile_from_tapered_bounds_matches_shapely_distances(make):
    path, left, right = make()
    profile = LaneWidthProfile.from_bounds(path, left, right)
    # The taper's two bends and the ends; the constant stretches need no knots in between.
    assert len(profile.s_m) <= 6
    left_line, right_line = shapely.LineString(left), shapely.LineString(right)
    road = Road(path, lane_width_m=2.5, n_lanes=1, lane_width_profile=profile)
    s = np.linspace(0.5, path.length_m - 0.5, 97)
    x, y = path.to_cartesian(s, np.zeros_like(s))
    centre = shapely.points(x, y)
    # Independent reference: the lane's width is the centre's distance to either bound.
    reference = shapely.distance(centre, left_line) + shapely.distance(centre, right_line)
    np.testing.assert_allclose(profile.width_at(s), reference, atol=0.02)
    # Each road edge lies on its bound.
    for edge, line in ((road.right_edge_at(s), right_line), (road.left_edge_at(s), left_line)):
        ex, ey = path.to_cartesian(s, edge)
        assert float(np.max(shapely.distance(shapely.points(ex, ey), line))) < 0.02


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(2.0, 5.0), min_size=2, max_size=9))
def test_measured_profile_is_the_built_one_within_its_tolerance(widths):
    # Bounds of a straight lane whose width is linear between stations 12 m apart.
    x = 12.0 * np.arange(len(widths))
    w = np.asarray(widths)
    path = ReferencePath.straight(float(x[-1]))
    left, right = np.column_stack([x, 0.5 * w]), np.column_stack([x, -0.5 * w])
    profile = LaneWidthProfile.from_bounds(path, left, right)
    s = np.linspace(0.0, x[-1], 200)
    np.testing.assert_allclose(profile.width_at(s), np.interp(s, x, w), atol=0.015)


def test_constant_bounds_give_a_single_knot():
    path, left, right = straight_taper()
    flat_left, flat_right = left.copy(), right.copy()
    flat_left[:, 1], flat_right[:, 1] = 1.6, -1.6
    profile = LaneWidthProfile.from_bounds(path, flat_left, flat_right)
    assert profile.is_constant and profile.width_m == pytest.approx((3.2,))


def test_bounds_that_do_not_overlap_the_path_are_refused():
    path = ReferencePath.straight(50.0)
    far = np.array([[100.0, 1.5], [150.0, 1.5]])
    with pytest.raises(InvalidInputError, match="no normal of the path crosses both bounds"):
        LaneWidthProfile.from_bounds(path, far, far - [0.0, 3.0])
    with pytest.raises(InvalidInputError, match=r"left bound \(piece 0\) needs at least two"):
        LaneWidthProfile.from_bounds(path, np.array([[0.0, 1.0]]), far)


# --- where the edges matter -------------------------------------------------------------------

def tapered_road(n_lanes: int = 2, traffic: str = "bi") -> Road:
    return Road(ReferencePath.straight(200.0), lane_width_m=2.5, n_lanes=n_lanes, traffic=traffic,  # type: ignore[arg-type]
                lane_width_profile=LaneWidthProfile((30.0, 70.0), (3.5, 2.5)))


@pytest.mark.parametrize("ego_s", [0.0, 20.0, 45.0, 90.0])
@pytest.mark.parametrize("margin", [0.0, 0.2])
def test_road_limits_follow_the_taper(ego_s, margin):
    road = tapered_road()
    context = ConstraintContext(ego_s, 0.0, 0.0, 8.0, RoadLayout.from_road(road), road=road)
    envelope = RoadLimitsGenerator(margin_m=margin).generate(context)
    s = np.linspace(ego_s, context.s_end_m, 50)
    lo, hi = envelope.lateral_at(s)
    # Closed form of the taper: right edge -w/2, left edge 1.5 w on two lanes.
    np.testing.assert_allclose(lo, -0.5 * taper(s) + margin, atol=1e-9)
    np.testing.assert_allclose(hi, 1.5 * taper(s) - margin, atol=1e-9)


def test_own_lane_allowance_follows_the_taper():
    road = tapered_road()
    context = ConstraintContext(10.0, 0.0, 0.0, 10.0, RoadLayout.from_road(road), road=road)
    envelope = OwnLaneAllowanceGenerator(allowance_m=0.5).generate(context)
    assert envelope is not None
    s = np.linspace(10.0, context.s_end_m, 50)
    np.testing.assert_allclose(envelope.lateral_at(s)[1], 0.5 * taper(s) + 0.5, atol=1e-9)


def test_road_limits_without_a_profile_are_the_constant_edges():
    road = Road(ReferencePath.straight(200.0), traffic="bi")
    context = ConstraintContext(10.0, 0.0, 0.0, 10.0, RoadLayout.from_road(road), road=road)
    envelope = RoadLimitsGenerator().generate(context)
    assert envelope.n_knots == 2
    assert envelope.constant_bounds()[:2].ravel().tolist() == [road.right_edge_d_m, road.left_edge_d_m]


@pytest.mark.parametrize("s,expected", [(15.0, None), (110.0, "road_boundary")])
def test_road_departure_uses_the_width_where_the_car_is(s, expected):
    # A car 1.6 m right of the centre: inside the 3.5 m lane, over the edge of the 2.5 m one.
    road = tapered_road(n_lanes=1, traffic="uni")
    spec = ScenarioSpec("taper", road, end_s_m=180.0)
    world = World(spec, vehicle_params=VehicleParams.midsize_sedan())
    assert world.collision(np.array([s, -0.75, 0.0, 5.0, 0.0])) == expected


def test_profile_round_trips_through_the_scenario_document():
    road = tapered_road()
    spec = ScenarioSpec("taper", road, end_s_m=180.0)
    back = scenario_from_dict(spec.to_dict())
    assert back.road == road and back.road.lane_width_profile == road.lane_width_profile
    # A road without a profile writes no profile key: the study's files are unchanged.
    flat = ScenarioSpec("flat", Road(road.reference_path), end_s_m=180.0)
    assert "lane_width_profile" not in flat.to_dict()["road"]


# --- filled by the CommonRoad loader -----------------------------------------------------------

@pytest.mark.parametrize("make", [straight_taper, arc_taper], ids=["straight", "arc"])
def test_commonroad_route_of_a_tapered_lanelet_has_its_width_profile(tmp_path, make):
    pytest.importorskip("commonroad.geometry.shape",
                        reason="needs the 'commonroad' extra (commonroad-io 2024.x, the range it pins)")
    from commonroad.scenario.lanelet import Lanelet, LaneletType

    from scenarios import load_scenario
    from tests.scenarios import commonroad_files as cr

    _path, left, right = make()
    lanelet = Lanelet(left, 0.5 * (left + right), right, 1, lanelet_type={LaneletType.URBAN})
    file = cr.write(tmp_path / "taper.xml", [lanelet], [], cr.initial(*(0.5 * (left[5] + right[5])), 0.0))
    road = load_scenario(file).road
    profile = road.lane_width_profile
    assert profile is not None and not profile.is_constant
    narrowest = float(taper(np.array(road.reference_path.length_m)))  # the end of the route
    assert profile.min_width_m == pytest.approx(narrowest, abs=0.02)
    # Independent reference: shapely's distances from the lanelet's centre to its bounds.
    s = np.linspace(1.0, road.reference_path.length_m - 1.0, 61)
    x, y = road.reference_path.to_cartesian(s, np.zeros_like(s))
    centre = shapely.points(x, y)
    reference = (shapely.distance(centre, shapely.LineString(left))
                 + shapely.distance(centre, shapely.LineString(right)))
    np.testing.assert_allclose(road.lane_width_at(s), reference, atol=0.02)
    ex, ey = road.reference_path.to_cartesian(s, road.right_edge_at(s))
    assert float(np.max(shapely.distance(shapely.points(ex, ey), shapely.LineString(right)))) < 0.02


def test_commonroad_lanelet_of_one_width_keeps_the_road_of_before(tmp_path):
    pytest.importorskip("commonroad.geometry.shape",
                        reason="needs the 'commonroad' extra (commonroad-io 2024.x, the range it pins)")
    from scenarios import load_scenario
    from tests.scenarios import commonroad_files as cr

    file = cr.write(tmp_path / "flat.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(20.0, 0.0))
    road = load_scenario(file).road
    assert road.lane_width_profile is None and road.lane_width_m == pytest.approx(3.5, abs=1e-6)


def test_commonroad_route_of_two_widths_steps_where_the_lanelets_meet(tmp_path):
    pytest.importorskip("commonroad.geometry.shape",
                        reason="needs the 'commonroad' extra (commonroad-io 2024.x, the range it pins)")
    from scenarios import load_scenario
    from tests.scenarios import commonroad_files as cr

    first = cr.lane(cr.straight(100.0, 11), 1, 3.5, successor=[2])
    second = cr.lane(cr.straight(100.0, 11) + np.array([100.0, 0.0]), 2, 3.0, predecessor=[1])
    road = load_scenario(cr.write(tmp_path / "two.xml", [first, second], [], cr.initial(20.0, 0.0))).road
    assert road.reference_path.length_m == pytest.approx(200.0, abs=0.01)
    # The nominal width is the narrower lanelet's; the edges follow each lanelet's own.
    assert road.lane_width_m == pytest.approx(3.0, abs=1e-6)
    s = np.concatenate([np.linspace(1.0, 99.0, 30), np.linspace(101.0, 199.0, 30)])
    x, y = road.reference_path.to_cartesian(s, np.zeros_like(s))
    centre = shapely.points(x, y)
    reference = np.where(
        s < 100.0,
        shapely.distance(centre, shapely.LineString(first.left_vertices))
        + shapely.distance(centre, shapely.LineString(first.right_vertices)),
        shapely.distance(centre, shapely.LineString(second.left_vertices))
        + shapely.distance(centre, shapely.LineString(second.right_vertices)))
    np.testing.assert_allclose(road.lane_width_at(s), reference, atol=0.01)


def test_a_tapered_road_round_trips_through_commonroad_xml(tmp_path):
    pytest.importorskip("commonroad.geometry.shape",
                        reason="needs the 'commonroad' extra (commonroad-io 2024.x, the range it pins)")
    from scenarios import load_scenario, save_scenario

    road = tapered_road(n_lanes=1, traffic="uni")
    spec = ScenarioSpec("taper", road, ego_start_s_m=10.0, ego_start_speed_mps=8.0, end_s_m=180.0)
    back = load_scenario(save_scenario(spec, tmp_path / "taper.xml")).road
    assert back.lane_width_profile is not None
    s = np.linspace(0.0, 200.0, 101)
    np.testing.assert_allclose(back.lane_width_at(s), road.lane_width_at(s), atol=0.01)
