"""Following a lead: the IDM speed bound against the model's closed-form steady-state gap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from constraints import (
    ConstraintContext,
    FollowingGenerator,
    FollowingSettings,
    RoadLayout,
    RoadUserTrack,
    idm_equilibrium_speed_mps,
)
from preempt_base import InvalidInputError
from scenarios import road_user_kind

BODY_FRONT, REAR, WIDTH = 3.7, 1.0, 1.8
IDM = FollowingSettings()


def _steady_gap(v, s0, t_gap, delta, v0):
    """Treiber, Hennecke & Helbing (2000): s*(v) = (s0 + v T) / sqrt(1 - (v/v0)^delta)."""
    return (s0 + v * t_gap) / math.sqrt(1.0 - (v / v0) ** delta)


@settings(max_examples=80, deadline=None)
@given(v=st.floats(0.0, 0.99), s0=st.floats(0.5, 5.0), t_gap=st.floats(0.5, 3.0),
       delta=st.sampled_from([1.0, 2.0, 4.0, 6.0]), v0=st.floats(5.0, 40.0))
def test_the_bound_at_the_steady_state_gap_is_its_speed(v, s0, t_gap, delta, v0):
    speed = v * v0
    idm = FollowingSettings(time_gap_s=t_gap, min_gap_m=s0, exponent=delta)
    gap = _steady_gap(speed, s0, t_gap, delta, v0)
    assert idm_equilibrium_speed_mps(np.array([gap]), idm, v0)[0] == pytest.approx(speed, abs=1e-6)


@pytest.mark.parametrize("gap", [2.5, 10.0, 35.0, 200.0])
def test_the_bound_is_the_root_brentq_finds(gap):
    v0 = 11.2
    reference = brentq(lambda v: _steady_gap(v, 2.0, 1.5, 4.0, v0) - gap, 0.0, v0 * (1 - 1e-12))
    assert idm_equilibrium_speed_mps(np.array([gap]), IDM, v0)[0] == pytest.approx(reference, abs=1e-7)
    assert idm_equilibrium_speed_mps(np.array([1.0, 2.0]), IDM, v0).tolist() == [0.0, 0.0]


def _context(*tracks, ego_s=50.0, ego_d=0.0, speed=10.0):
    return ConstraintContext(ego_s_m=ego_s, ego_d_m=ego_d, ego_heading_rad=0.0, ego_speed_mps=speed,
                             layout=RoadLayout(lane_width_m=3.5, n_lanes=2, road_type="bi",
                                               speed_limit_mps=11.2),
                             extras={"road_users": tuple(tracks)})


def _car(s, d=0.0, vs=8.0):
    return RoadUserTrack(road_user_kind("car"), s, d, vs, 0.0, 4.5, 1.8)


def _expected(lead, s, ego_s=50.0, speed=10.0):
    """The bound's definition: IDM equilibrium speed of the predicted gap, and the stopping bound."""
    rear_then = lead.s_m + lead.vs_mps * (s - ego_s) / speed - 0.5 * lead.length_m
    gap = rear_then - (s + BODY_FRONT)
    lead_stops_at = lead.s_m - 0.5 * lead.length_m + lead.vs_mps ** 2 / (2 * IDM.brake_mps2)
    stop_gap = lead_stops_at - (s + BODY_FRONT) - 2.0
    return np.minimum(idm_equilibrium_speed_mps(gap, IDM, 11.2),
                      np.sqrt(2 * IDM.brake_mps2 * np.maximum(stop_gap, 0.0)))


@pytest.mark.parametrize("vs", [0.0, 4.0, 8.0, 10.0])
def test_the_bound_is_the_equilibrium_speed_of_the_predicted_gap(vs):
    lead = _car(90.0, vs=vs)
    env = FollowingGenerator(BODY_FRONT, REAR, WIDTH, passing=None).generate(_context(lead))
    assert env.n_knots >= 10
    assert np.allclose(env.speed_upper_mps, _expected(lead, env.s_m), atol=1e-9)
    # At the ego, the speed at which the IDM keeps the present gap (a lead at the ego's speed).
    if vs == 10.0:
        assert env.at(50.0)[3][0] == pytest.approx(
            idm_equilibrium_speed_mps(np.array([90.0 - 2.25 - 50.0 - BODY_FRONT]), IDM, 11.2)[0])


def test_behind_a_standing_lead_the_bound_ends_at_zero_s0_behind_it():
    lead = _car(80.0, vs=0.0)
    env = FollowingGenerator(BODY_FRONT, REAR, WIDTH, passing=None).generate(_context(lead))
    stop = 80.0 - 2.25 - BODY_FRONT - IDM.min_gap_m
    assert np.all(env.speed_upper_mps[env.s_m >= stop] == 0.0)
    assert np.all(env.speed_upper_mps[env.s_m < stop] > 0.0)


@pytest.mark.parametrize("track", [
    _car(90.0, d=3.5, vs=8.0),       # in the other lane
    _car(90.0, d=0.0, vs=-8.0),      # driving against the ego: the yielding generator's
    _car(40.0, d=0.0, vs=8.0),       # behind the ego
])
def test_road_users_out_of_the_corridor_are_not_followed(track):
    assert FollowingGenerator(BODY_FRONT, REAR, WIDTH).generate(_context(track)) is None


def test_a_stopped_car_with_room_to_pass_is_not_followed_but_one_without_is():
    stopped = _car(80.0, d=0.0, vs=0.0)
    assert FollowingGenerator(BODY_FRONT, REAR, WIDTH).generate(_context(stopped)) is None
    # An oncoming car in the other lane takes away the room to pass: follow (stop behind) instead.
    oncoming = RoadUserTrack(road_user_kind("car"), 95.0, 3.5, -9.0, 0.0, 4.5, 1.8)
    context = _context(stopped, oncoming)
    context.extras["oncoming"] = (oncoming,)
    env = FollowingGenerator(BODY_FRONT, REAR, WIDTH).generate(context)
    assert env is not None and env.at(80.0 - 2.25 - BODY_FRONT - 2.0)[3][0] < 1.0


def test_settings_say_what_is_wrong():
    with pytest.raises(InvalidInputError, match="time_gap_s"):
        FollowingSettings(time_gap_s=0.0)
    with pytest.raises(InvalidInputError, match="exponent"):
        FollowingSettings(exponent=0.5)
