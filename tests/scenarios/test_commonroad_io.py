"""Reading and writing CommonRoad XML: hand-made files, the study's round trip, bad files."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("commonroad", reason="CommonRoad tests need the 'commonroad' extra (commonroad-io)")
pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins "
                           "(2026.1 has no commonroad.geometry.shape)")

from commonroad.geometry.shape import Circle, Rectangle
from commonroad.scenario.obstacle import ObstacleType

from preempt_base import ScenarioFileError
from scenarios import STUDY_SCENARIO_NAMES, World, load_scenario, save_scenario, study_scenario
from scenarios.scripted import ScriptedScenarioSpec
from tests.scenarios import commonroad_files as cr
from vehicle import VehicleParams

LR = VehicleParams.bmw_320i().lr_m
CAR_SHAPE = Rectangle(length=4.5, width=1.8)


def test_parked_van_near_the_lane_is_a_near_right_hazard(tmp_path):
    # 10 % of its 2 m width on the 3.5 m lane: centre at y = -1.75 - 0.8.
    path = cr.write(tmp_path / "van.xml", [cr.lane(cr.straight(), 1)], [cr.parked(5, 80.0, -2.55)],
                    cr.initial(20.0, 0.0))
    spec = load_scenario(path)
    assert isinstance(spec, ScriptedScenarioSpec)
    (h,) = spec.hazards
    assert h.s_m == pytest.approx(80.0, abs=0.01) and h.d_m == pytest.approx(-2.55, abs=0.01)
    assert h.length_m == pytest.approx(5.2, abs=0.01) and h.width_m == pytest.approx(2.0, abs=0.01)
    assert (h.kind, h.closeness, h.side) == ("van", "near", "right")
    # The ego's rear axle sits lr behind the file's (centre-of-gravity) position.
    assert spec.ego_start_s_m == pytest.approx(20.0 - LR, abs=0.01)
    assert spec.road.n_lanes == 1 and spec.road.lane_width_m == pytest.approx(3.5, abs=0.01)


@pytest.mark.parametrize("radius,angle", [(60.0, 1.2), (25.0, 2.0), (200.0, 0.4)])
def test_curved_road_follows_the_lanelet_within_a_centimetre(tmp_path, radius, angle):
    centre = cr.arc(radius, angle)
    lanelet = cr.lane(centre, 1)
    path = cr.write(tmp_path / "curve.xml", [lanelet], [], cr.initial(*centre[3], 3 * angle / 59, 8.0))
    ref = load_scenario(path).road.reference_path
    for vertices, offset in ((lanelet.center_vertices, 0.0), (lanelet.left_vertices, 1.75),
                             (lanelet.right_vertices, -1.75)):
        _s, d = ref.to_frenet(vertices[:, 0], vertices[:, 1])
        np.testing.assert_allclose(d, offset, atol=0.01)
    # Independent reference: the arc's curvature and length.
    assert ref.length_m == pytest.approx(radius * angle, abs=0.01)
    mid = np.linspace(1.0, ref.length_m - 1.0, 40)
    # The writer rounds vertices to 0.1 mm, which moves the biarcs' curvature by up to ~1 %.
    np.testing.assert_allclose(ref.curvature(mid), 1.0 / radius, atol=5e-4)
    np.testing.assert_allclose(ref.heading(mid), mid / radius, atol=1e-3)


def test_two_way_road_with_an_oncoming_car_on_a_025_s_grid(tmp_path):
    own = cr.lane(cr.straight(), 1, adjacent_left=2, adjacent_left_same_direction=False)
    other_centre = cr.straight()[::-1] + np.array([0.0, 3.5])
    other = cr.lane(other_centre, 2, adjacent_left=1, adjacent_left_same_direction=False)
    xy = np.column_stack([150.0 - 2.5 * np.arange(21), np.full(21, 3.5)])  # 10 m/s on a 0.25 s grid
    car = cr.trajectory_obstacle(7, ObstacleType.CAR, CAR_SHAPE, xy, math.pi, 10.0)
    path = cr.write(tmp_path / "two_way.xml", [own, other], [car], cr.initial(20.0, 0.0), dt=0.25,
                    goal_steps=(0, 20))
    spec = load_scenario(path)
    assert spec.road.traffic == "bi" and spec.road.n_lanes == 2
    assert spec.time_step_s == 0.25 and spec.max_duration_s == pytest.approx(5.0)
    (user,) = spec.scripted_users
    np.testing.assert_allclose(user.times_s, 0.25 * np.arange(21))
    # Between grid points it is interpolated: at 0.1 s it has driven 1 m.
    assert user.pose(0.1)[0] == pytest.approx(149.0)
    world = World(spec, vehicle_params=VehicleParams.bmw_320i())
    ego = np.array([20.0 - LR, 0.0, 0.0, 10.0, 0.0])
    # Reported with its own kind; driving against the road is in its road-frame velocity.
    (seen,) = [o for o in world.visible_objects(ego) if o.kind == "car"]
    assert seen.s_m == pytest.approx(150.0, abs=0.01) and seen.vs_mps == pytest.approx(-10.0)
    assert seen.d_m == pytest.approx(3.5, abs=0.01)
    assert abs(seen.heading_rad) == pytest.approx(math.pi, abs=1e-3)
    assert not seen.parked and seen.predicted is None


def test_occluded_pedestrian_is_hidden_then_seen(tmp_path):
    van = cr.parked(5, 60.0, -2.55)
    walk = np.column_stack([np.full(50, 63.3), np.linspace(-2.55, 1.0, 50)])
    ped = cr.trajectory_obstacle(6, ObstacleType.PEDESTRIAN, Circle(0.3), walk, 0.5 * math.pi,
                                 0.7)
    path = cr.write(tmp_path / "occluded.xml", [cr.lane(cr.straight(), 1)], [van, ped], cr.initial(20.0, 0.0))
    spec = load_scenario(path)
    world = World(spec)
    behind = np.array([20.0, 0.0, 0.0, 10.0, 0.0])
    assert not [o for o in world.visible_objects(behind) if o.kind == "pedestrian"]
    for _ in range(40):  # 4 s: it has walked onto the lane, in plain view
        world.step(behind, 0.1)
    (seen,) = [o for o in world.visible_objects(behind) if o.kind == "pedestrian"]
    assert seen.d_m == pytest.approx(-2.55 + 3.55 * 40 / 49, abs=0.01)


def test_recorded_ego_trajectory_is_left_out(tmp_path):
    xy = np.column_stack([20.0 + np.arange(30.0), np.zeros(30)])
    ego_record = cr.trajectory_obstacle(9, ObstacleType.CAR, CAR_SHAPE, xy, 0.0, 10.0)
    path = cr.write(tmp_path / "record.xml", [cr.lane(cr.straight(), 1)], [ego_record], cr.initial(20.0, 0.0))
    spec = load_scenario(path)
    assert spec.ignored_obstacle_ids == (9,) and spec.scripted_users == ()


def test_occupancy_sets_are_reported_as_pedestrians_covering_each_set(tmp_path):
    ped = cr.occupancy_pedestrian(6, 60.0, -2.2, steps=10, rise=0.3)
    path = cr.write(tmp_path / "sets.xml", [cr.lane(cr.straight(), 1)], [ped], cr.initial(20.0, 0.0))
    spec = load_scenario(path)
    (user,) = spec.scripted_users
    assert user.set_based and user.occupancy_times_s.size == 10
    seen = [o for o in World(spec).visible_objects(np.array([20.0, 0, 0, 10.0, 0])) if o.kind == "pedestrian"]
    assert len(seen) == 11  # its footprint now and the ten sets ahead
    top = max(o.d_m + 0.5 * o.width_m for o in seen)
    assert top >= -2.2 + 0.4 + 3.0 - 1e-3  # the highest set (step 10) is covered (file keeps 0.1 mm)


@pytest.mark.parametrize("name", STUDY_SCENARIO_NAMES)
def test_study_scenarios_round_trip_through_xml(tmp_path, name):
    spec = study_scenario(name)
    back = load_scenario(save_scenario(spec, tmp_path / f"{name}.xml"))
    assert back.road.n_lanes == spec.road.n_lanes and back.road.traffic == spec.road.traffic
    assert back.road.lane_width_m == pytest.approx(spec.road.lane_width_m, abs=0.01)
    assert back.road.reference_path.length_m == pytest.approx(spec.road.reference_path.length_m, abs=0.01)
    assert back.ego_start_s_m == pytest.approx(spec.ego_start_s_m, abs=0.01)
    assert back.ego_start_d_m == pytest.approx(spec.ego_start_d_m, abs=0.01)
    assert back.ego_start_speed_mps == pytest.approx(spec.ego_start_speed_mps)
    (h0,), (h1,) = spec.hazards, back.hazards
    for key in ("s_m", "d_m", "length_m", "width_m"):
        assert getattr(h1, key) == pytest.approx(getattr(h0, key), abs=0.01), key
    assert (h1.kind, h1.closeness, h1.side) == (h0.kind, h0.closeness, h0.side)
    assert len(back.scripted_users) == len(spec.pedestrians) + len(spec.oncoming)


def test_curved_scenario_round_trip_keeps_the_bent_hazard(tmp_path):
    from scenarios import family_scenario

    spec = next(s for s in (family_scenario("random", i) for i in range(40))
                if any(seg.curvature_1pm != 0.0 for seg in s.road.reference_path.segments))
    back = load_scenario(save_scenario(spec, tmp_path / "curved.xml"))
    for h0, h1 in zip(spec.hazards, back.hazards, strict=True):
        assert (h1.s_m, h1.d_m) == pytest.approx((h0.s_m, h0.d_m), abs=0.01)
        assert (h1.length_m, h1.width_m) == pytest.approx((h0.length_m, h0.width_m), abs=0.01)


def test_malformed_xml_names_the_file(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<commonRoad><lanelet id='1'>", encoding="utf-8")
    with pytest.raises(ScenarioFileError, match=r"broken\.xml.*commonRoad"):
        load_scenario(bad)


def test_no_planning_problem(tmp_path):
    path = cr.write(tmp_path / "nopp.xml", [cr.lane(cr.straight(), 1)], [], None)
    with pytest.raises(ScenarioFileError, match=r"nopp\.xml.*planningProblem.*no planning problem"):
        load_scenario(path)


def test_start_off_every_lanelet(tmp_path):
    path = cr.write(tmp_path / "off.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(20.0, 30.0))
    with pytest.raises(ScenarioFileError, match=r"off\.xml.*initialState.*lies on no lanelet"):
        load_scenario(path)


def test_lanelet_the_ego_cannot_follow(tmp_path):
    # A hairpin of 0.3 m radius at x = 20: no car turns that tightly.
    zigzag = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [20.3, 0.3], [20.0, 0.6], [10.0, 0.6]])
    path = cr.write(tmp_path / "kink.xml", [cr.lane(zigzag, 1)], [], cr.initial(5.0, 0.0))
    with pytest.raises(ScenarioFileError, match=r"kink\.xml.*lanelet.*route 1.*cannot follow"):
        load_scenario(path)


@pytest.mark.parametrize("variation", [0, 1, 2])
def test_network_streets_round_trip_through_xml(tmp_path, variation):
    from scenarios import family_scenario

    spec = family_scenario("network", variation)
    back = load_scenario(save_scenario(spec, tmp_path / "street.xml"))
    ref0, ref1 = spec.road.reference_path, back.road.reference_path
    assert ref1.length_m == pytest.approx(ref0.length_m, abs=0.01)
    s = np.linspace(0.0, ref0.length_m, 50)
    x0, y0 = ref0.point(s)
    _s1, d1 = ref1.to_frenet(x0, y0)
    np.testing.assert_allclose(d1, 0.0, atol=0.01)
    assert (back.road.traffic, back.road.n_lanes) == (spec.road.traffic, spec.road.n_lanes)
    got = np.array([(h.s_m, h.d_m, h.length_m, h.width_m) for h in back.hazards])
    ordered = sorted(spec.hazards, key=lambda h: h.s_m)
    want = np.array([(h.s_m, h.d_m, h.length_m, h.width_m) for h in ordered])
    np.testing.assert_allclose(got, want, atol=0.01)
    assert [h.side for h in back.hazards] == [h.side for h in ordered]


def test_unsupported_obstacle_shape(tmp_path):
    from commonroad.geometry.shape import ShapeGroup
    from commonroad.scenario.obstacle import StaticObstacle

    # A tractor and its trailer as one obstacle: a shape group, which the loader does not read.
    truck = ShapeGroup([Rectangle(length=3.0, width=2.5, center=np.array([3.0, 0.0])),
                        Rectangle(length=6.0, width=2.5, center=np.array([-1.5, 0.0]))])
    obstacle = StaticObstacle(5, ObstacleType.TRUCK, truck, cr.initial(60.0, -3.0, 0.0, 0.0))
    path = cr.write(tmp_path / "truck.xml", [cr.lane(cr.straight(), 1)], [obstacle], cr.initial(20.0, 0.0))
    with pytest.raises(ScenarioFileError, match=r"truck\.xml.*staticObstacle id=5.*unsupported shape"):
        load_scenario(path)


@pytest.mark.parametrize(("n_lanes", "traffic"), [(1, "uni"), (2, "bi"), (3, "uni"), (3, "bi"), (4, "bi")])
def test_lane_count_and_direction_round_trip(tmp_path, n_lanes, traffic):
    import dataclasses

    from scenarios import ReferencePath, Road

    spec = study_scenario("van-near-uni")
    road = Road(ReferencePath.straight(220.0), n_lanes=n_lanes, traffic=traffic)
    spec = dataclasses.replace(spec, road=road, hazards=(), pedestrians=())
    back = load_scenario(save_scenario(spec, tmp_path / "lanes.xml"))
    assert (back.road.n_lanes, back.road.traffic) == (n_lanes, traffic)
