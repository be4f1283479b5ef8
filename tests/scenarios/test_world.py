"""The world: visibility by occlusion, pedestrian emergence, oncoming cars, collisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from preempt_base import InvalidInputError
from scenarios import Hazard, Pedestrian, ReferencePath, Road, ScenarioSpec, World, study_scenario
from vehicle import VehicleParams

PARAMS = VehicleParams()


def _pose(s, d=0.0, heading=0.0, speed=10.0):
    return np.array([s, d, heading, speed, 0.0])  # straight road along +x from the origin


def _line_of_sight_by_hand(eye, target, box):
    """Independent reference: does the segment eye->target miss an axis-aligned box?
    Liang-Barsky clipping of the segment against the box."""
    (x0, y0), (x1, y1) = eye, target
    xmin, xmax, ymin, ymax = box
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0 - xmin), (dx, xmax - x0), (-dy, y0 - ymin), (dy, ymax - y0)):
        if p == 0.0:
            if q < 0:
                return True
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return True
    return False


def test_pedestrian_behind_van_is_hidden_from_far_back_and_visible_once_line_of_sight_opens():
    spec = study_scenario("van-near-uni", emergence_probability=0.0)
    world = World(spec, seed=0, eye_offset_m=1.3)
    hazard = spec.hazards[0]
    far_back = [world.pedestrian_visible(0, _pose(s)) for s in (20.0, 50.0, 80.0, 100.0)]
    assert not any(far_back)
    # Once the ego is beside the van's front, the view past its front end is open.
    assert world.pedestrian_visible(0, _pose(hazard.front_s_m))
    # From the other lane the pedestrian becomes visible from further back than from the own lane.
    first_own = next(s for s in np.arange(60.0, 120.0, 0.25) if world.pedestrian_visible(0, _pose(s, 0.0)))
    first_other = next(s for s in np.arange(60.0, 120.0, 0.25) if world.pedestrian_visible(0, _pose(s, 3.5)))
    assert first_other < first_own


@pytest.mark.parametrize("d_ego", [0.0, 1.5, 3.5])
def test_visibility_matches_hand_geometry(d_ego):
    spec = study_scenario("truck-near-uni", emergence_probability=0.0)
    world = World(spec, seed=0, eye_offset_m=0.0)
    h = spec.hazards[0]
    box = (h.rear_s_m, h.front_s_m, h.d_m - 0.5 * h.width_m, h.d_m + 0.5 * h.width_m)
    ps, pd = world.pedestrians[0].s_m, world.pedestrians[0].d_m
    r = 0.95 * spec.pedestrians[0].radius_m
    angles = np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
    outcomes = set()
    for s in np.arange(40.0, 118.0, 0.75):
        expected = any(
            _line_of_sight_by_hand((s, d_ego), (ps + r * math.cos(a), pd + r * math.sin(a)), box)
            for a in angles
        )
        assert world.pedestrian_visible(0, _pose(s, d_ego)) == expected, s
        outcomes.add(expected)
    assert outcomes == {True, False}  # the sweep crosses the moment the view opens


def test_emergence_follows_the_probability_and_the_seed():
    spec = study_scenario("van-far-uni")
    draws = [World(spec, seed=k).pedestrian_will_emerge for k in range(600)]
    share = np.mean(draws)
    # Binomial(600, 0.3): the standard deviation is 0.019; 4 sigma bounds.
    assert abs(share - 0.3) < 0.075
    assert [World(spec, seed=k).pedestrian_will_emerge for k in range(50)] == draws[:50]


def test_pedestrian_walks_out_on_the_time_to_arrival_trigger_and_crosses():
    spec = study_scenario("van-near-uni", emergence_probability=1.0)
    world = World(spec, seed=0)
    ped = world.pedestrians[0]
    start_d = ped.d_m
    front = PARAMS.body_front_m
    gap_at = ped.s_m - spec.pedestrians[0].radius_m
    # Ego at 10 m/s: the trigger (TTA 2 s) fires once the front bumper is within 20 m.
    world.step(_pose(gap_at - front - 25.0), 0.1)
    assert not ped.walking
    world.step(_pose(gap_at - front - 19.0), 0.1)
    assert ped.walking and ped.emerged_at_s is not None
    for _ in range(10):
        world.step(_pose(gap_at - front - 19.0, speed=0.0), 0.1)
    assert ped.d_m - start_d == pytest.approx(11 * 0.1 * 1.4)


def test_distance_trigger():
    road = Road(ReferencePath.straight(200.0))
    hazard = Hazard.parked(road, 100.0)
    spec = ScenarioSpec(
        "d", road, (hazard,), (Pedestrian(0, 1.0, trigger_tta_s=None, trigger_distance_m=8.0),), end_s_m=150.0
    )
    world = World(spec, seed=1)
    gap_at = world.pedestrians[0].s_m - 0.3 - PARAMS.body_front_m
    world.step(_pose(gap_at - 9.0, speed=0.5), 0.1)
    assert not world.pedestrians[0].walking
    world.step(_pose(gap_at - 7.0, speed=0.5), 0.1)
    assert world.pedestrians[0].walking


def test_oncoming_car_moves_against_the_road_and_is_seen():
    spec = study_scenario("van-near-bi")
    world = World(spec, seed=0)
    s0, d0 = world.oncoming_sd(0)
    for _ in range(10):
        world.step(_pose(20.0), 0.1)
    s1, d1 = world.oncoming_sd(0)
    assert s1 == pytest.approx(s0 - 9.0) and d1 == d0 == 3.5
    kinds = [o.kind for o in world.visible_objects(_pose(20.0))]
    assert kinds.count("hazard") == 1 and "oncoming" in kinds
    car = next(o for o in world.visible_objects(_pose(20.0)) if o.kind == "oncoming")
    assert car.vs_mps == -9.0 and car.heading_rad == pytest.approx(math.pi)


@pytest.mark.parametrize(("lateral", "hidden"), [(0.0, True), (1.0, True), (2.0, False), (6.0, False)])
def test_the_oncoming_car_blocks_the_line_of_sight_like_every_vehicle(lateral, hidden):
    # The eye 30 m behind the car on its lane's centre line, a point 10 m beyond it moved left by
    # `lateral`: on the straight road the sight line passes the car's centre at lateral * 30 / 40,
    # so (closed form) it meets the 1.85 m wide car iff that is within its half width.
    world = World(study_scenario("van-near-bi"), seed=0)
    s, d = world.oncoming_sd(0)
    half = 0.5 * world.spec.oncoming[0].width_m
    assert (abs(lateral) * 30.0 / 40.0 <= half) == hidden
    seen = world.line_of_sight((s - 30.0, d), np.array([[s + 10.0, d + lateral]]))
    assert bool(seen[0]) == (not hidden)


@pytest.mark.parametrize(
    ("pose", "expected"),
    [
        (_pose(60.0), None),
        (_pose(110.0 - 2.6 - PARAMS.body_front_m + 0.2, -2.0), "hazard"),
        (_pose(60.0, -1.2), "road_boundary"),
        (_pose(60.0, 4.8), "road_boundary"),
    ],
)
def test_collision_kinds(pose, expected):
    world = World(study_scenario("van-near-uni"), seed=0)
    assert world.collision(pose, PARAMS) == expected


def test_pedestrian_and_oncoming_collisions():
    world = World(study_scenario("van-near-bi", emergence_probability=1.0), seed=0)
    ped = world.pedestrians[0]
    ped.d_m = 0.0  # standing in the ego lane
    assert world.collision(_pose(ped.s_m - PARAMS.body_front_m - 0.1), PARAMS) == "pedestrian"
    s_car, d_car = world.oncoming_sd(0)
    assert world.collision(_pose(s_car - 4.0, d_car), PARAMS) == "oncoming"


def test_object_states_for_logging():
    world = World(study_scenario("truck-far-bi"), seed=0)
    states = world.object_states()
    assert [s["kind"] for s in states] == ["hazard", "pedestrian", "oncoming"]
    assert all(len(s["footprint_xy_m"]) >= 4 for s in states)


def test_bad_world_inputs_raise():
    with pytest.raises(InvalidInputError, match="ScenarioSpec"):
        World("van-near-uni")  # type: ignore[arg-type]
    world = World(study_scenario("van-near-uni"), seed=0)
    with pytest.raises(InvalidInputError, match="dt_s"):
        world.step(_pose(0.0), 0.0)
    with pytest.raises(InvalidInputError, match="ego_state"):
        world.step(np.array([np.nan, 0, 0, 0, 0]), 0.1)
