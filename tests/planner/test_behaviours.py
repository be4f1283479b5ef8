"""Following, yielding and passing in closed loop on the project's own street.

The planner drives a plant (kinematic bicycle with actuator lag) on the study's straight
street; the road users are scripted here, perceived with the contract's fields. Each behaviour
is checked against its own reference: the IDM's closed-form steady-state gap, the stopping
distance before a predicted conflict, and the clearance a pass keeps (shapely's distances
between the footprints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import shapely

from constraints import FollowingSettings, PassingSettings, YieldingSettings
from planner import MpcController, Planner, PlannerSettings, default_generators
from scenarios import ReferencePath, Road, study_scenario
from scenarios.world import ego_footprint
from vehicle import KinematicBicycle, Plant, VehicleParams

PARAMS = VehicleParams()
UNI = study_scenario("van-near-uni").road
BI = study_scenario("van-near-bi").road
ONE_LANE = Road(ReferencePath.straight(600.0), n_lanes=1, traffic="uni", speed_limit_mps=11.2)
"""A street with no room to pass: a lead is followed whatever it does."""


@dataclass(frozen=True)
class Seen:
    """A perceived road user with the contract's fields."""

    kind: str
    s_m: float
    d_m: float
    length_m: float
    width_m: float
    vs_mps: float = 0.0
    vd_mps: float = 0.0


@pytest.fixture(scope="module")
def controller():
    return MpcController(PARAMS, PlannerSettings().mpc)


def _box(road, obj):
    """The road user's footprint in the world frame (the road is straight)."""
    x, y = road.reference_path.to_cartesian(obj.s_m, obj.d_m)
    return shapely.box(float(x) - 0.5 * obj.length_m, float(y) - 0.5 * obj.width_m,
                       float(x) + 0.5 * obj.length_m, float(y) + 0.5 * obj.width_m)


def _drive(controller, road, users, seconds, policy="lane-keeping", start_s=20.0, speed=10.0):
    """Closed loop at 10 Hz; ``users(t)`` gives the perceived road users at time t.

    Returns per step: time, road-frame state, the users, and the least distance between the
    ego's footprint and theirs.
    """
    planner = Planner(road, default_generators(PARAMS, policy), PARAMS, controller=controller)
    path = road.reference_path
    x, y = path.to_cartesian(start_s, 0.0)
    plant = Plant(KinematicBicycle(PARAMS), np.array([float(x), float(y), 0.0, speed, 0.0]))
    log = []
    for k in range(round(seconds / 0.1)):
        t = 0.1 * k
        seen = users(t)
        result = planner.plan(plant.state, seen)
        body = ego_footprint(plant.state, PARAMS)
        gap = min((float(shapely.distance(body, _box(road, o))) for o in seen), default=math.inf)
        log.append((t, result.frenet_state.copy(), seen, gap))
        plant.step(result.first_input)
    return log


def _steady_gap(v, idm, v0):
    return (idm.min_gap_m + v * idm.time_gap_s) / math.sqrt(1.0 - (v / v0) ** idm.exponent)


def test_following_a_lead_that_brakes_converges_to_the_idm_gap_and_stops_behind_it(controller):
    idm = FollowingSettings()
    v_lead, brake_at, decel = 8.0, 20.0, 3.0

    def lead_s(t):
        if t <= brake_at:
            return 50.0 + v_lead * t
        dt = min(t - brake_at, v_lead / decel)
        return 50.0 + v_lead * brake_at + v_lead * dt - 0.5 * decel * dt * dt

    def lead_v(t):
        return v_lead if t <= brake_at else max(v_lead - decel * (t - brake_at), 0.0)

    log = _drive(controller, ONE_LANE, lambda t: [Seen("car", lead_s(t), 0.0, 4.5, 1.8, lead_v(t))], 30.0)
    front = PARAMS.body_front_m
    gaps = {round(t, 1): lead_s(t) - 2.25 - (state[0] + front) for t, state, _seen, _d in log}
    assert min(d for *_, d in log) > 0.5  # never closer than half a metre
    reference = _steady_gap(v_lead, idm, ONE_LANE.speed_limit_mps)
    assert gaps[19.5] == pytest.approx(reference, rel=0.05)
    assert gaps[19.5] == pytest.approx(gaps[16.0], abs=0.3)  # settled
    assert log[-1][1][3] < 0.1  # standing, or nearly
    # Stopped behind it at the standstill gap's closed form s0 + body_front_m (5.75 m): the
    # generator's bound reaches zero where the rear axle leaves s0 to the lead, and the MPC
    # holds the rear axle to the tightest bound over the stretch the body covers, whose front
    # end reaches that point body_front_m earlier (docs/behaviours.md, "Standstill gap").
    assert gaps[29.9] == pytest.approx(idm.min_gap_m + PARAMS.body_front_m, abs=0.1)


@pytest.mark.parametrize("gap_m", [3.4, 6.0])
def test_a_lead_that_cuts_in_close_is_dropped_back_from_no_harder_than_the_floors(controller, gap_m):
    # A lead a little faster than the ego, closer than the IDM's steady-state gap (a cut-in, or a
    # recorded scene that starts so): the ego drops back braking no harder than the generator's
    # floors allow, the IDM's comfortable deceleration (2 m/s^2) or, inside the RSS distance,
    # RSS's proper response (FollowingSettings.brake_mps2, 3 m/s^2), and keeps s0 to the lead.
    # Floors the MPC read one body front early asked for 8 m/s from 8.8 m/s at the first knot:
    # the car braked at its limit, 8 m/s^2, for 0.4 s.
    idm = FollowingSettings()
    v_ego, v_lead = 8.8, 9.1
    start = 20.0
    lead0 = start + PARAMS.body_front_m + gap_m + 2.25

    def lead_s(t):
        return lead0 + v_lead * t

    log = _drive(controller, ONE_LANE, lambda t: [Seen("car", lead_s(t), 0.0, 4.5, 1.8, v_lead)], 3.0,
                 start_s=start, speed=v_ego)
    speeds = np.array([state[3] for _t, state, _seen, _d in log])
    decel = -np.diff(speeds) / 0.1
    # Mean over the first second, then the peak: the plant's actuator lag makes the MPC catch up
    # with a braking profile that starts now, 1.5 m/s^2 over it at most.
    assert (v_ego - speeds[10]) / 1.0 <= idm.brake_mps2 + 0.5
    assert decel.max() <= idm.brake_mps2 + 1.5
    gaps = [lead_s(t) - 2.25 - (state[0] + PARAMS.body_front_m) for t, state, _seen, _d in log]
    assert min(gaps) >= min(gap_m, idm.min_gap_m) - 0.05


def test_yielding_to_a_car_crossing_at_a_junction_stops_short_of_its_path(controller):
    """A car crosses the street at s = 75 m from the right at 3 m/s; the ego waits for it."""
    yielding = YieldingSettings()

    def crossing(t):
        return [Seen("car", 75.0, -12.0 + 3.0 * t, 1.8, 4.5, 0.0, 3.0)]

    log = _drive(controller, UNI, crossing, 14.0)
    assert min(d for *_, d in log) > 1.0
    near_edge = 75.0 - 0.9
    fronts = [state[0] + PARAMS.body_front_m for t, state, seen, _d in log
              if abs(seen[0].d_m) < 0.5 * 4.5 + 0.5 * PARAMS.width_m + yielding.lateral_margin_m]
    assert fronts, "the crossing car never reached the ego's path"
    # While the car is in the ego's path, the front stays short of it by the margin (the
    # stopping profile's own reference: it ends margin_m before the conflict).
    assert max(fronts) <= near_edge - yielding.margin_m + 0.3
    assert log[-1][1][0] > 80.0  # and goes on once it has crossed


@pytest.mark.parametrize(("kind", "d", "vs", "size", "clearance"), [
    ("car", 0.0, 0.0, (4.5, 1.8), PassingSettings().clearance_m),       # stopped in the lane
    ("bicycle", -1.0, 3.0, (1.8, 0.6), PassingSettings().vulnerable_clearance_m),  # a slow cyclist
])
def test_passing_a_stopped_car_or_a_slow_cyclist_keeps_the_clearance(controller, kind, d, vs, size,
                                                                     clearance):
    def user(t):
        return [Seen(kind, 70.0 + vs * t, d, size[0], size[1], vs)]

    log = _drive(controller, UNI, user, 16.0)
    final = log[-1]
    assert final[1][0] > final[2][0].s_m + 10.0, "the ego did not pass"
    # The lateral clearance beside the user, to a few centimetres of the corridor's tolerance.
    beside = [dist for t, state, seen, dist in log if abs(state[0] + 1.0 - seen[0].s_m) < 2.0]
    assert beside and min(beside) >= clearance - 0.1
    assert all(state[1] - 0.5 * PARAMS.width_m > UNI.right_edge_d_m for _t, state, _s, _d in log)


def test_a_stopped_car_is_not_passed_against_oncoming_traffic(controller):
    """Two-way street, a car stopped in the ego's lane, an oncoming car: wait behind, then pass."""
    def users(t):
        return [Seen("car", 70.0, 0.0, 4.5, 1.8), Seen("car", 140.0 - 9.0 * t, 3.5, 4.5, 1.8, -9.0)]

    log = _drive(controller, BI, users, 22.0)
    # No contact. (Swinging out from the follower's standstill 2 m behind the car, the body
    # comes within about 0.25 m of it, under the 0.5 m a pass at speed keeps.)
    assert min(d for *_, d in log) > 0.0
    # While the oncoming car is beside the stopped one, the ego is still behind the stopped car.
    meeting = [state for t, state, seen, _d in log if abs(seen[1].s_m - 70.0) < 10.0]
    assert meeting and all(state[0] + PARAMS.body_front_m < 70.0 - 2.25 for state in meeting)
    assert log[-1][1][0] > 80.0
