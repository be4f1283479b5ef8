"""The simulated driver: evasion onset, mirrored symmetry, several hazards, braking."""

from __future__ import annotations

import numpy as np
import pytest

from preempt_base import InvalidInputError
from scenarios import Hazard, Pedestrian, ReferencePath, Road, ScenarioSpec, study_scenario
from scenarios.road import Traffic
from study import DriverParams, SimulatedDriver, drive_episode, estimate_onset_distance_m

CALM = DriverParams(steering_noise_radps=0.0)


def _one_lane(path: ReferencePath, side: str, with_pedestrian: bool) -> ScenarioSpec:
    road = Road(path, n_lanes=1, traffic="uni")
    hazard = Hazard.parked(road, 100.0, kind="van", closeness="near", side=side)
    peds = (Pedestrian(0, emergence_probability=1.0),) if with_pedestrian else ()
    return ScenarioSpec(f"one-lane-{side}", road, (hazard,), peds, ego_start_s_m=10.0, end_s_m=140.0)


@pytest.mark.parametrize("with_pedestrian", [False, True])
@pytest.mark.parametrize(
    "path",
    [ReferencePath.straight(160.0), ReferencePath([(40.0, 0.0), (60.0, 0.004), (60.0, -0.003)])],
    ids=["straight", "curved"],
)
def test_mirrored_scenario_gives_mirrored_drive(path, with_pedestrian):
    spec = _one_lane(path, "right", with_pedestrian)
    mirror = spec.mirrored()
    assert mirror.hazards[0].side == "left" and mirror.hazards[0].d_m == -spec.hazards[0].d_m
    a = drive_episode(spec, CALM, seed=3)
    b = drive_episode(mirror, CALM, seed=3)
    assert a.collision == b.collision
    assert len(a.t_s) == len(b.t_s)
    np.testing.assert_allclose(b.s_m, a.s_m, atol=1e-6)
    np.testing.assert_allclose(b.d_m, -a.d_m, atol=1e-6)
    np.testing.assert_allclose(b.states[:, 1], -a.states[:, 1], atol=1e-6)  # world y mirrored
    np.testing.assert_allclose(b.states[:, 3], a.states[:, 3], atol=1e-9)  # same speeds
    assert np.max(a.d_m) > 0.3  # it did evade (leftwards from a right-side hazard)


@pytest.mark.parametrize("name", ["van-near-uni", "truck-far-bi"])
def test_evasion_starts_near_d_thresh_and_clears_the_hazard(name):
    spec = study_scenario(name, emergence_probability=0.0)
    hazard = spec.hazards[0]
    rec = drive_episode(spec, CALM, seed=0)
    assert rec.collision is None
    y = rec.s_m - hazard.s_m
    onset = CALM.onset_distance_m(hazard, spec.traffic)
    # The wheel turns a little before D_thresh (the plan is made so that the departure the
    # estimator finds is D_thresh); before it the car is within 2 cm of straight ahead.
    assert np.all(np.abs(rec.d_m[y < -onset - 2.0]) < 0.02)
    assert estimate_onset_distance_m(y, rec.d_m) == pytest.approx(onset, rel=0.08)
    beside = np.abs(y) < 0.5 * hazard.length_m
    assert np.all(rec.d_m[beside] - 0.5 * 1.85 > hazard.inner_edge_d_m + 0.5)


def test_two_way_road_keeps_the_body_near_its_lane():
    rec = drive_episode(study_scenario("truck-near-bi", emergence_probability=0.0), CALM, seed=0)
    # Pure pursuit overshoots the evasion's sharp closing bend by a few centimetres.
    assert np.max(rec.d_m) + 0.5 * 1.85 <= 1.75 + CALM.max_intrusion_bi_m + 0.1


def test_several_hazards_in_sequence_are_each_evaded():
    road = Road(ReferencePath.straight(330.0), traffic="uni")
    hazards = tuple(
        Hazard.parked(road, s, kind=k, closeness="near")
        for s, k in ((90.0, "van"), (170.0, "truck"), (260.0, "van"))
    )
    spec = ScenarioSpec("three", road, hazards, ego_start_s_m=10.0, end_s_m=300.0, max_duration_s=60.0)
    rec = drive_episode(spec, CALM, seed=0)
    assert rec.collision is None
    for h in hazards:
        beside = np.abs(rec.s_m - h.s_m) < 1.0
        assert np.all(rec.d_m[beside] > 1.0)
    between = np.abs(rec.s_m - 215.0) < 1.0  # far enough from both neighbours to return
    assert np.all(rec.d_m[between] < np.min(rec.d_m[np.abs(rec.s_m - 170.0) < 1.0]))


def test_driver_brakes_for_a_visible_pedestrian_after_its_reaction_time():
    spec = study_scenario("van-far-uni", emergence_probability=1.0)
    slow = DriverParams(steering_noise_radps=0.0, cruise_speed_mps=6.0, reaction_time_s=0.5)
    rec = drive_episode(spec.__class__(**{**spec.__dict__, "ego_start_speed_mps": 6.0}), slow, seed=0)
    seen = np.flatnonzero(rec.pedestrian_visible & rec.pedestrian_walking)
    assert len(seen) > 0
    t_seen = rec.t_s[seen[0]]
    dv = np.diff(rec.states[:, 3]) / 0.1
    braking = rec.t_s[1:][dv < -4.0]
    assert len(braking) > 0 and braking[0] >= t_seen + 0.5 - 1e-9


def test_act_returns_a_command_and_reset_forgets_hazards():
    spec = study_scenario("van-near-uni")
    driver = SimulatedDriver(CALM, spec, rng=0)
    from scenarios import World

    world = World(spec, 0)
    state = np.array([95.0, 0.0, 0.0, 10.0, 0.0])
    command = driver.act(state, world.visible_objects(state), 0.0)
    assert command.shape == (2,) and np.all(np.isfinite(command))
    beside = spec.hazards[0].front_s_m  # the ramp starts at the preview point, 105 m
    assert float(driver.lateral_reference_m(beside)) > 0.5
    driver.reset()
    assert float(driver.lateral_reference_m(beside)) == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reaction_time_s": -0.1}, "reaction_time_s"),
        ({"cruise_speed_mps": 0.0}, "cruise_speed_mps"),
        ({"d_thresh_uni_m": float("nan")}, "d_thresh_uni_m"),
        ({"brake_decel_mps2": 40.0}, "brake_decel_mps2"),
    ],
)
def test_bad_driver_params_raise(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        DriverParams(**kwargs)


def test_driver_needs_a_road():
    with pytest.raises(InvalidInputError, match="Road or ScenarioSpec"):
        SimulatedDriver(CALM, "street")  # type: ignore[arg-type]


def _row_of_cars(gaps_m: list[float], traffic: Traffic = "uni") -> ScenarioSpec:
    road = Road(ReferencePath.straight(300.0), traffic=traffic)
    hazards, rear = [], 100.0
    for gap in [0.0, *gaps_m]:
        rear += gap
        hazards.append(Hazard.parked(road, rear + 2.25, "car", "near", "right", 4.5, 1.8))
        rear += 4.5
    return ScenarioSpec("row", road, tuple(hazards), ego_start_s_m=10.0, end_s_m=rear + 40.0,
                        max_duration_s=60.0)


@pytest.mark.parametrize("traffic", ["uni", "bi"])
def test_a_row_of_parked_cars_is_one_occluder_held_to_its_last_front(traffic):
    # Gaps up to 4 m: one occluder (scenarios.rows, the constraints' rule), so the driver keeps
    # its offset along the whole row instead of swinging back towards the kerb at a gap.
    spec = _row_of_cars([1.0, 3.0, 0.5, 2.5, 4.0], traffic)
    rec = drive_episode(spec, CALM, seed=0)
    assert rec.collision is None
    first, last = spec.hazards[0], spec.hazards[-1]
    along = (rec.s_m > first.s_m) & (rec.s_m < last.front_s_m)
    assert np.min(rec.d_m[along]) > 0.5
    for before, after in zip(spec.hazards, spec.hazards[1:], strict=False):
        gap = (rec.s_m > before.front_s_m) & (rec.s_m < after.rear_s_m)
        beside_before = np.abs(rec.s_m - before.s_m) < 1.0
        # No swing back towards the kerb at a gap (a few cm of settling after the closing bend).
        assert np.min(rec.d_m[gap]) >= np.min(rec.d_m[beside_before]) - 0.1
    for h in spec.hazards:  # the body keeps clear of every car's flank
        beside = (rec.s_m > h.rear_s_m - 3.75) & (rec.s_m < h.front_s_m + 0.95)
        assert np.all(rec.d_m[beside] - 0.5 * 1.85 > h.inner_edge_d_m + 0.3)


def test_a_row_is_met_like_its_first_car_and_passed_like_a_long_occluder():
    row = _row_of_cars([1.0, 1.0, 1.0])
    alone = _row_of_cars([])
    a = drive_episode(row, CALM, seed=0)
    b = drive_episode(alone, CALM, seed=0)
    y_a, y_b = a.s_m - row.hazards[0].s_m, b.s_m - alone.hazards[0].s_m
    # The onset is the first car's: the row does not make the driver start earlier ...
    onset = estimate_onset_distance_m(y_b, b.d_m)
    assert estimate_onset_distance_m(y_a, a.d_m) == pytest.approx(onset, abs=1.0)
    # ... but the offset is a long occluder's (a truck's clearance, 0.4 m more than a car's, up
    # to the one-way road's limit), not the car's own.
    beside = np.abs(y_a) < 1.0
    assert np.min(a.d_m[beside]) > np.max(b.d_m[np.abs(y_b) < 1.0]) + 0.15

