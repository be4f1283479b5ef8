"""The emergency generator: stop whenever physics allows, swerve only when feasible, never speed up."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import EmergencyGenerator, EmergencySettings, PedestrianObservation
from preempt_base import InvalidInputError
from vehicle import VehicleParams

PARAMS = VehicleParams()
FRONT = PARAMS.body_front_m


def _generator(**kwargs: float) -> EmergencyGenerator:
    return EmergencyGenerator(FRONT, PARAMS.rear_overhang_m, PARAMS.width_m, EmergencySettings(**kwargs))


def _envelope(gen: EmergencyGenerator, speed: float, ped: PedestrianObservation, d: float = 0.0):
    return gen.envelope(0.0, d, speed, 40.0, [ped], -1.75, 5.25)


def test_creeping_car_close_to_a_pedestrian_stops_instead_of_swerving():
    """The issue's case: 2 m/s, pedestrian's near edge 0.6 m ahead of the bumper. The old 1 m
    margin judged the stop impossible and asked for a swerve no car can make at 2 m/s."""
    gen = _generator()
    ped = PedestrianObservation(s_m=FRONT + 0.9, d_m=-1.6, vd_mps=1.4)
    env = _envelope(gen, 2.0, ped)
    lo, hi, _vlo, vhi = env.at(np.array([0.0, 0.3]))
    assert np.all(hi - lo < PARAMS.width_m + 1.0)  # straight line, no swerve
    # stop line where braking at 8 m/s^2 from now ends: 0.25 m ahead, 0.35 m short of the edge
    braking = 2.0**2 / (2 * 8.0)
    assert env.at(braking)[3][0] == pytest.approx(0.0, abs=1e-6)
    assert vhi[0] == pytest.approx(2.0)


@pytest.mark.parametrize(("speed", "gap", "expected"), [
    (2.0, 0.6, True),     # 0.2 + 0.25 m needed
    (2.0, 0.4, False),    # 0.45 m needed
    (10.0, 7.0, False),   # 1.0 + 6.25 m needed
    (10.0, 7.5, True),
    (0.0, 0.1, True),
    (5.0, 0.0, False),
])
def test_stop_possible_is_latency_plus_braking_distance(speed, gap, expected):
    gen = _generator()
    needed = speed * 0.1 + speed**2 / 16.0  # independent: v t_l + v^2 / (2 a)
    assert gen.stop_possible(speed, gap) == (gap > 0.0 and needed < gap) == expected


def test_full_margin_kept_when_reachable():
    gen = _generator()
    ped = PedestrianObservation(s_m=30.0, d_m=-1.0, vd_mps=1.4)
    env = _envelope(gen, 8.0, ped)
    stop = 30.0 - 0.3 - 1.0 - FRONT
    assert env.at(stop)[3][0] == pytest.approx(0.0, abs=1e-6)
    profile = np.sqrt(2 * 8.0 * np.maximum(stop - env.s_m, 0.0))  # at the knots, capped at 8 m/s
    np.testing.assert_allclose(env.speed_upper_mps, np.minimum(profile, 8.0), atol=1e-9)


def test_infeasible_swerve_brakes_and_feasible_one_swerves():
    gen = _generator()
    # 13 m/s, near edge 11 m ahead: no stop (1.3 + 10.6 m needed); standing pedestrian needs a
    # 0.5 m shift to the left, which the car makes in 0.75 s
    standing = PedestrianObservation(s_m=FRONT + 11.3, d_m=-1.2, vd_mps=0.0)
    env = _envelope(gen, 13.0, standing)
    lo, _hi, _, _ = env.at(standing.s_m - FRONT + 0.5)
    assert lo[0] > standing.d_m
    # the same pedestrian 4 m ahead: 0.5 m in 0.2 s is beyond the car, so it brakes
    close = PedestrianObservation(s_m=FRONT + 4.3, d_m=-1.2, vd_mps=0.0)
    env = _envelope(gen, 13.0, close)
    lo, hi, _, vhi = env.at(np.array([0.0, 2.0]))
    assert np.all(hi - lo < PARAMS.width_m + 1.0) and vhi[1] < 13.0


def test_swerve_reach_grows_with_time_and_respects_the_lateral_acceleration():
    gen = _generator(latency_s=0.0)
    assert gen.swerve_reach_m(2.0, 1.0) < 0.05  # creeping: a swerve is out of reach
    # 10 m/s over 10 m (1 s): cubic ramp 100 * 0.2 / 6 = 3.3 m, capped at 4 / 2 = 2 m
    assert gen.swerve_reach_m(10.0, 10.0) == pytest.approx(2.0)
    assert gen.swerve_reach_m(0.0, 10.0) == 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 15.0), st.floats(0.5, 40.0), st.floats(-3.0, 3.0), st.floats(-1.5, 1.5))
def test_never_faster_than_now_towards_a_visible_pedestrian(speed, ahead, d, vd):
    gen = _generator()
    ped = PedestrianObservation(s_m=FRONT + ahead, d_m=d, vd_mps=vd)
    env = _envelope(gen, speed, ped)
    if env is not None:
        assert np.all(env.speed_upper_mps <= speed + 1e-9)


def test_settings_are_validated():
    with pytest.raises(InvalidInputError, match="latency_s"):
        EmergencySettings(latency_s=-0.1)
    with pytest.raises(InvalidInputError, match="swerve_lateral_accel_mps2"):
        EmergencySettings(swerve_lateral_accel_mps2=0.0)


@pytest.mark.parametrize(("ego_s", "pedestrian", "message"), [
    (0.0, PedestrianObservation(s_m=20.0, d_m=-1.0, vd_mps=1.4, radius_m=float("nan")),
     "speed_upper_mps contains NaN at knots"),
    (float("nan"), PedestrianObservation(s_m=20.0, d_m=-1.0, vd_mps=1.4),
     "ego_s_m must be a finite number, got nan"),
])
def test_a_nan_reaches_a_message_that_names_it(ego_s, pedestrian, message):
    """Garbage from a direct caller is named, never passed on in an envelope."""
    with pytest.raises(InvalidInputError, match=message):
        _generator().envelope(ego_s, 0.0, 8.0, 40.0, [pedestrian], -1.75, 5.25)
