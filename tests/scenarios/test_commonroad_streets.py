"""Real streets from CommonRoad files built here: road users of every kind, junctions, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("commonroad", reason="CommonRoad tests need the 'commonroad' extra (commonroad-io)")
pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins "
                           "(2026.1 has no commonroad.geometry.shape)")

from commonroad.common.util import Interval
from commonroad.geometry.shape import Circle, Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
from commonroad.scenario.state import CustomState
from commonroad.scenario.trajectory import Trajectory

from preempt_base import ScenarioFileError
from scenarios import World, load_scenario
from tests.scenarios import commonroad_files as cr
from vehicle import VehicleParams

CAR = Rectangle(length=4.5, width=1.8)
LR = VehicleParams.bmw_320i().lr_m


def _straight_scene(tmp_path, name, obstacles, dt=0.1, goal_steps=(0, 40)):
    return load_scenario(cr.write(tmp_path / f"{name}.xml", [cr.lane(cr.straight(), 1)], obstacles,
                                  cr.initial(20.0, 0.0), dt=dt, goal_steps=goal_steps))


def _ego(x=20.0, y=0.0):
    return np.array([x - LR, y, 0.0, 10.0, 0.0])


def _braking_lead(obstacle_id=7, x0=50.0, v0=10.0, decel=3.0, steps=41, dt=0.1):
    t = dt * np.arange(steps)
    v = np.maximum(v0 - decel * t, 0.0)
    t_stop = v0 / decel
    x = x0 + np.where(t < t_stop, v0 * t - 0.5 * decel * t**2, 0.5 * v0 * t_stop)
    states = [CustomState(time_step=k, position=np.array([x[k], 0.0]), orientation=0.0, velocity=float(v[k]))
              for k in range(1, steps)]
    from commonroad.prediction.prediction import TrajectoryPrediction

    return (DynamicObstacle(obstacle_id, ObstacleType.CAR, CAR, cr.initial(x[0], 0.0, 0.0, v0),
                            TrajectoryPrediction(Trajectory(1, states), CAR)), t, x, v)


def test_a_lead_car_that_brakes_is_a_car_ahead_with_its_speed_along_the_road(tmp_path):
    lead, _t, x, v = _braking_lead()
    spec = _straight_scene(tmp_path, "lead", [lead])
    world = World(spec)
    for k in (0, 10, 20, 40):  # closed form: v = v0 - a t, s = x0 + v0 t - a t^2 / 2 until it stops
        world.reset()
        for _ in range(k):
            world.step(_ego(), 0.1)
        (seen,) = world.visible_objects(_ego())
        assert seen.kind == "car" and not seen.parked and seen.predicted is None
        # The file keeps 0.1 mm and 1e-4 m/s.
        assert seen.s_m == pytest.approx(x[k], abs=1e-3) and seen.d_m == pytest.approx(0.0, abs=1e-3)
        assert seen.vs_mps == pytest.approx(v[k], abs=1e-3) and seen.vd_mps == pytest.approx(0.0, abs=1e-3)
        assert seen.heading_rad == pytest.approx(0.0, abs=1e-3)
        assert (seen.length_m, seen.width_m) == pytest.approx((4.5, 1.8))


def test_file_predictions_are_the_files_own_future_path_only_when_asked(tmp_path):
    lead, t, x, _v = _braking_lead()
    spec = _straight_scene(tmp_path, "lead", [lead])
    world = World(spec, file_predictions=True)
    for _ in range(10):
        world.step(_ego(), 0.1)
    (seen,) = world.visible_objects(_ego())
    later = t[10:]
    np.testing.assert_allclose(seen.predicted[:, 0], later - t[10], atol=1e-9)
    np.testing.assert_allclose(seen.predicted[:, 1], x[10:], atol=1e-3)
    np.testing.assert_allclose(seen.predicted[:, 2], 0.0, atol=1e-3)
    assert World(spec).visible_objects(_ego())[0].predicted is None


def _junction(tmp_path, name, goal_on, obstacles=(), extra=()):
    """Lanelet 1 (x 0..60) forks into 2 (straight on, x 60..160) and 3 (a left turn of radius 20 m);
    lanelet 4 crosses lanelet 2 at x = 100 heading +y."""
    straight = cr.straight(60.0, 13)
    on = np.column_stack([np.linspace(60.0, 160.0, 21), np.zeros(21)])
    a = np.linspace(0.0, 0.5 * math.pi, 30)
    left = np.column_stack([60.0 + 20.0 * np.sin(a), 20.0 * (1.0 - np.cos(a))])
    cross = np.column_stack([np.full(21, 100.0), np.linspace(-50.0, 50.0, 21)])
    lanelets = [cr.lane(straight, 1, successor=[2, 3]), cr.lane(on, 2, predecessor=[1]),
                cr.lane(left, 3, predecessor=[1]), cr.lane(cross, 4), *extra]
    start = cr.initial(20.0, 0.0)
    path = cr.write(tmp_path / f"{name}.xml", lanelets, list(obstacles), None)
    goal_xy = {2: (150.0, 0.0), 3: (80.0, 19.0), 4: (100.0, 45.0), 5: (300.0, 300.0)}[goal_on]
    _with_goal(path, start, goal_xy)
    return path


def _with_goal(path, start, goal_xy):
    """Rewrite ``path`` with a planning problem whose goal is a 6 m square at ``goal_xy``."""
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import FileFormat

    from scenarios.commonroad_io import read_commonroad_file

    scenario, _ = read_commonroad_file(path)
    goal = GoalRegion([CustomState(time_step=Interval(0, 60),
                                   position=Rectangle(6.0, 6.0, center=np.array(goal_xy)))])
    problems = PlanningProblemSet([PlanningProblem(900, start, goal)])
    CommonRoadFileWriter(scenario, problems, author="tests", affiliation="", source="tests", tags=set(),
                         file_format=FileFormat.XML).write_to_file(str(path), OverwriteExistingFile.ALWAYS)


@pytest.mark.parametrize(("goal_on", "point", "heading"), [
    (2, (150.0, 0.0), 0.0),
    (3, (60.0 + 20.0 * math.sin(1.3), 20.0 * (1.0 - math.cos(1.3))), 1.3),  # 1.3 rad into the turn
])
def test_the_route_follows_successors_towards_the_goal_position(tmp_path, goal_on, point, heading):
    spec = load_scenario(_junction(tmp_path, f"fork{goal_on}", goal_on))
    ref = spec.road.reference_path
    # Through the fork onto the goal's lanelet, within the stated 0.25 m of its centre line,
    # heading as the lanelet does there.
    s, d = ref.to_frenet(*point)
    assert abs(float(d)) <= 0.25 and 0.0 < float(s) <= ref.length_m
    assert float(ref.heading(float(s))) == pytest.approx(heading, abs=0.05)


def test_a_car_crossing_at_the_junction_moves_across_the_road(tmp_path):
    xy = np.column_stack([np.full(41, 100.0), np.linspace(-30.0, -10.0, 41)])  # 5 m/s heading +y
    car = cr.trajectory_obstacle(8, ObstacleType.CAR, CAR, xy, 0.5 * math.pi, 5.0)
    spec = load_scenario(_junction(tmp_path, "cross", 2, [car]))
    (seen,) = World(spec).visible_objects(_ego())
    assert seen.kind == "car" and seen.s_m == pytest.approx(100.0, abs=1e-3)
    assert seen.d_m == pytest.approx(-30.0, abs=1e-3)
    # The file keeps the heading to 1e-4 rad.
    assert seen.vs_mps == pytest.approx(0.0, abs=1e-3) and seen.vd_mps == pytest.approx(5.0, abs=1e-3)
    assert seen.heading_rad == pytest.approx(0.5 * math.pi, abs=1e-3)


def test_a_goal_no_successor_reaches_is_refused(tmp_path):
    path = _junction(tmp_path, "nowhere", 4)
    with pytest.raises(ScenarioFileError, match=r"nowhere\.xml.*goalState.*no route to the goal"):
        load_scenario(path)


def test_a_cyclist_in_the_lane_is_a_bicycle_that_does_not_hide_what_is_behind_it(tmp_path):
    ride = np.column_stack([40.0 + 0.5 * np.arange(41), np.full(41, 0.5)])  # 5 m/s near the kerb
    bike = cr.trajectory_obstacle(3, ObstacleType.BICYCLE, Rectangle(1.8, 0.6), ride, 0.0, 5.0)
    walker = cr.trajectory_obstacle(4, ObstacleType.PEDESTRIAN, Circle(0.3),
                                    np.tile([[60.0, 0.5]], (41, 1)), 0.0, 0.0)
    spec = _straight_scene(tmp_path, "bike", [bike, walker])
    kinds = sorted(o.kind for o in World(spec).visible_objects(_ego(y=0.5)))
    assert kinds == ["bicycle", "pedestrian"]
    (seen,) = [o for o in World(spec).visible_objects(_ego()) if o.kind == "bicycle"]
    assert seen.vs_mps == pytest.approx(5.0) and seen.d_m == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize(("car_y", "hidden"), [(0.0, True), (2.0, True), (2.4, False), (-3.0, False)])
def test_a_moving_car_blocks_the_line_of_sight(tmp_path, car_y, hidden):
    # A car heading +y (4.5 m along y) at x = 50 between the eye (on y = 0) and a pedestrian
    # standing at (70, 0): by closed form the sight line y = 0 meets it iff |car_y| <= 2.25.
    car = cr.trajectory_obstacle(8, ObstacleType.CAR, CAR, np.tile([[50.0, car_y]], (41, 1)),
                                 0.5 * math.pi, 0.0)
    ped = cr.trajectory_obstacle(4, ObstacleType.PEDESTRIAN, Circle(0.01), np.tile([[70.0, 0.0]], (41, 1)),
                                 0.0, 0.0)
    spec = _straight_scene(tmp_path, "blocked", [car, ped])
    world = World(spec, eye_offset_m=LR)  # the eye at (20, 0)
    kinds = [o.kind for o in world.visible_objects(_ego())]
    assert ("pedestrian" not in kinds) == hidden
    assert world.line_of_sight((20.0, 0.0), np.array([[70.0, 0.0]]))[0] == (not hidden)


def test_a_recorded_car_that_never_moves_is_a_parked_vehicle_hazard(tmp_path):
    still = np.column_stack([80.0 + 0.004 * np.arange(41), np.full(41, -2.55)])  # 0.16 m in 4 s
    car = cr.trajectory_obstacle(5, ObstacleType.CAR, CAR, still, 0.0, 0.0)
    creeping = np.column_stack([120.0 + 0.02 * np.arange(41), np.full(41, -2.55)])  # 0.8 m: it moves
    other = cr.trajectory_obstacle(6, ObstacleType.CAR, CAR, creeping, 0.0, 0.2)
    spec = _straight_scene(tmp_path, "parked", [car, other])
    (hazard,) = spec.hazards
    assert (hazard.kind, hazard.side, hazard.closeness) == ("parkedVehicle", "right", "near")
    assert hazard.s_m == pytest.approx(80.0, abs=0.01) and hazard.d_m == pytest.approx(-2.55, abs=0.01)
    assert (hazard.length_m, hazard.width_m) == pytest.approx((4.5, 1.8), abs=0.01)
    (user,) = spec.scripted_users
    assert user.object_id == 6 and user.kind == "car"
    seen = {o.kind: o for o in World(spec).visible_objects(_ego())}
    assert seen["hazard"].parked and not seen["car"].parked


def test_a_parked_car_standing_across_the_road_stays_an_obstacle_of_its_kind(tmp_path):
    across = cr.trajectory_obstacle(5, ObstacleType.BUS, Rectangle(12.0, 2.5),
                                    np.tile([[80.0, 0.0]], (41, 1)), 0.5 * math.pi, 0.0)
    spec = _straight_scene(tmp_path, "across", [across])
    assert spec.hazards == ()
    (user,) = spec.scripted_users
    assert user.kind == "parkedVehicle" and user.parked
    world = World(spec)
    (seen,) = world.visible_objects(_ego())
    assert seen.kind == "parkedVehicle" and seen.parked
    assert world.collision(np.array([80.0 - 2.0, 0.0, 0.0, 0.0, 0.0])) == "parkedVehicle"


def test_an_unknown_obstacle_type_is_an_obstacle_with_its_footprint(tmp_path):
    thing = cr.trajectory_obstacle(9, ObstacleType.UNKNOWN, Rectangle(2.0, 1.0),
                                   np.column_stack([60.0 + 0.1 * np.arange(41), np.zeros(41)]), 0.0, 1.0)
    spec = _straight_scene(tmp_path, "unknown", [thing])
    world = World(spec)
    (seen,) = world.visible_objects(_ego())
    assert seen.kind == "unknown" and (seen.length_m, seen.width_m) == pytest.approx((2.0, 1.0))
    assert world.collision(np.array([60.0 - 3.0, 0.0, 0.0, 0.0, 0.0])) == "unknown"
    assert world.collision(_ego()) is None


def _edit(path, old, new):
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("size", ["0.0", "-4.5"])
def test_a_road_user_of_no_positive_size_is_refused(tmp_path, size):
    lead, *_ = _braking_lead(obstacle_id=7)
    path = cr.write(tmp_path / "size.xml", [cr.lane(cr.straight(), 1)], [lead], cr.initial(20.0, 0.0))
    _edit(path, "<length>4.5</length>", f"<length>{size}</length>")
    expected = r"size\.xml.*dynamicObstacle id=7.*shape/rectangle/length.*allowed \(0, 100\] m"
    with pytest.raises(ScenarioFileError, match=expected):
        load_scenario(path)


def test_a_trajectory_with_missing_time_steps_is_refused(tmp_path):
    states = [CustomState(time_step=k, position=np.array([50.0 + k, 0.0]), orientation=0.0, velocity=10.0)
              for k in (1, 2, 3, 5, 6)]
    from commonroad.prediction.prediction import TrajectoryPrediction

    gappy = DynamicObstacle(7, ObstacleType.CAR, CAR, cr.initial(50.0, 0.0, 0.0, 10.0),
                            TrajectoryPrediction(Trajectory(1, states), CAR))
    path = cr.write(tmp_path / "gaps.xml", [cr.lane(cr.straight(), 1)], [gappy], cr.initial(20.0, 0.0))
    with pytest.raises(ScenarioFileError,
                       match=r"gaps\.xml.*dynamicObstacle id=7.*trajectory.*from time step 3 to 5"):
        load_scenario(path)


@pytest.mark.parametrize("dt", [2.0, 5.0])
def test_a_time_step_the_loader_cannot_resample_is_refused(tmp_path, dt):
    path = cr.write(tmp_path / "coarse.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(20.0, 0.0), dt=dt,
                    goal_steps=(0, 4))
    with pytest.raises(ScenarioFileError,
                       match=r"coarse\.xml.*timeStepSize.*cannot be resampled.*\(0, 1\] s"):
        load_scenario(path)



@pytest.mark.parametrize("kind", ["car", "bicycle", "parkedVehicle", "unknown", "priorityVehicle"])
def test_a_scripted_user_takes_every_kind_of_the_table(kind):
    from scenarios import ROAD_USER_KINDS, ScriptedUser

    user = ScriptedUser(kind, 1, np.array([0.0, 1.0]), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 4.5, 1.8)
    assert user.info is ROAD_USER_KINDS[kind]
    assert user.parked == (ROAD_USER_KINDS[kind].mobility == "static")


def test_a_scripted_user_of_a_name_outside_the_table_is_refused_with_the_names():
    from preempt_base import InvalidInputError
    from scenarios import ScriptedUser

    with pytest.raises(InvalidInputError,
                       match=r"kind must be a name of ROAD_USER_KINDS \(car, truck.*got 'lorry'"):
        ScriptedUser("lorry", 1, np.array([0.0]), np.zeros((1, 2)), np.zeros(1), np.zeros(1), 4.5, 1.8)
