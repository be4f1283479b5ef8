"""Yielding, passing, the lateral-acceleration limit and the aggregator's body-wide corridor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import (
    ConstraintAggregator,
    ConstraintContext,
    Envelope,
    LateralAccelerationGenerator,
    PassingGenerator,
    RoadLayout,
    RoadUserTrack,
    YieldingGenerator,
    YieldingSettings,
)
from scenarios import PathSegment, ReferencePath, Road, road_user_kind

BODY_FRONT, REAR, WIDTH = 3.7, 1.0, 1.8


def _context(*tracks, speed=10.0, road=None, traffic="uni", oncoming=()):
    return ConstraintContext(ego_s_m=50.0, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=speed,
                             layout=RoadLayout(lane_width_m=3.5, n_lanes=2, road_type=traffic,
                                               speed_limit_mps=11.2), road=road,
                             extras={"road_users": tuple(tracks), "oncoming": tuple(oncoming)})


def _user(kind, s, d, vs=0.0, vd=0.0, size=(4.5, 1.8), predicted=None):
    return RoadUserTrack(road_user_kind(kind), s, d, vs, vd, size[0], size[1], predicted=predicted)


@settings(max_examples=40, deadline=None)
@given(s_cross=st.floats(65.0, 95.0), d0=st.floats(-15.0, -5.0), vd=st.floats(2.0, 6.0))
def test_yielding_stops_the_front_short_of_the_crossing(s_cross, d0, vd):
    """The bound is sqrt(2 a (s_conflict - margin - s_front)), zero beyond (the profile's closed form)."""
    car = _user("car", s_cross, d0, 0.0, vd, size=(1.8, 4.5))
    st_ = YieldingSettings()
    gen = YieldingGenerator(BODY_FRONT, REAR, WIDTH)
    env = gen.generate(_context(car))
    conflict = gen.conflict_m(_context(car), car)
    if env is None:
        # Only when, in continuous time, the car enters the ego lane's strip after the ego has
        # cleared its stretch, or leaves it before the ego arrives, by the time margin, or enters
        # it beyond the 5 s horizon (to one prediction step, the generator's sampling).
        half = 0.5 * WIDTH + st_.lateral_margin_m
        t_in, t_out = (-half - 2.25 - d0) / vd, (half + 2.25 - d0) / vd
        ego_in = (s_cross - 0.9 - (50.0 + BODY_FRONT)) / 10.0
        ego_out = (s_cross + 0.9 + BODY_FRONT + REAR - (50.0 + BODY_FRONT)) / 10.0
        assert conflict is None
        clears_first = ego_out + st_.time_margin_s < t_in + st_.dt_s
        gone_before = ego_in - st_.time_margin_s > t_out - st_.dt_s
        beyond_horizon = t_in > 5.0 - st_.dt_s
        assert clears_first or gone_before or beyond_horizon
        return
    assert conflict == pytest.approx(s_cross - 0.9)
    stop = conflict - st_.margin_m - BODY_FRONT
    s = env.s_m
    assert np.allclose(env.speed_upper_mps, np.sqrt(2 * st_.decel_mps2 * np.maximum(stop - s, 0.0)))


@pytest.mark.parametrize(("track", "applies"), [
    (_user("car", 80.0, 0.0, vs=8.0), False),                    # a lead in the lane: followed
    (_user("car", 80.0, 3.5, vs=8.0), False),                    # beside, staying there
    (_user("car", 70.0, -0.2, vs=10.5, vd=-0.5), False),         # ahead, turning off: followed
    (_user("car", 60.0, 0.5, vs=2.0, vd=0.9), True),             # slower, turning across the pass
    (_user("car", 70.0, 0.0, vs=0.5, vd=5.0, size=(1.8, 4.5)), True),  # crossing the path now
    (_user("bicycle", 80.0, -4.0, vd=1.5, size=(1.8, 0.6)), True),  # swerving into the lane
    (_user("car", 80.0, 0.0, vs=-8.0), True),                    # oncoming in the ego's lane
    (_user("pedestrian", 70.0, -4.0, vd=1.4, size=(0.6, 0.6)), False),  # the emergency generator's
    (_user("pedestrian", 70.0, -4.0, size=(0.6, 0.6),
           predicted=np.array([[0.0, 70.0, -4.0], [2.0, 70.0, -1.0], [4.0, 70.0, 2.0]])), True),
])
def test_what_is_yielded_to(track, applies):
    env = YieldingGenerator(BODY_FRONT, REAR, WIDTH).generate(_context(track))
    assert (env is not None) == applies


def _reference_conflicts(context, tracks, gen):
    """The yielding rule step by step in plain Python (the module docstring), for constant velocity."""
    st_ = gen.settings
    hi = 0.5 * gen.width_m + st_.lateral_margin_m
    front = context.ego_s_m + gen.body_front_m
    speed = max(context.ego_speed_mps, st_.min_speed_mps)
    body = gen.body_front_m + gen.rear_overhang_m
    steps = [k * st_.dt_s for k in range(round(context.horizon_s / st_.dt_s) + 1)]
    out = []
    for tr in tracks:
        if tr.name == "pedestrian":
            continue
        at = [(tr.s_m + tr.vs_mps * t, tr.d_m + tr.vd_mps * t) for t in steps]
        inside = [d + 0.5 * tr.width_m > -hi and d - 0.5 * tr.width_m < hi for _, d in at]
        heading_out = tr.vs_mps > 2.0 * abs(tr.vd_mps) and tr.vs_mps >= context.ego_speed_mps
        lead = inside[0] and tr.vs_mps >= -0.2 and (all(inside) or heading_out)
        ahead = [i and s + 0.5 * tr.length_m > front and not lead
                 for i, (s, _) in zip(inside, at, strict=True)]
        if not any(ahead):
            continue
        near = min(s - 0.5 * tr.length_m for a, (s, _) in zip(ahead, at, strict=True) if a)
        far = max(s + 0.5 * tr.length_m for a, (s, _) in zip(ahead, at, strict=True) if a)
        t_in = min(t for a, t in zip(ahead, steps, strict=True) if a)
        t_out = max(t for a, t in zip(ahead, steps, strict=True) if a)
        ego_in, ego_out = max(near - front, 0.0) / speed, (far + body - front) / speed
        if not (ego_out + st_.time_margin_s < t_in or ego_in - st_.time_margin_s > t_out):
            out.append(near)
    return out


_TRACK = st.tuples(st.sampled_from(["car", "bicycle", "truck"]), st.floats(30.0, 140.0),
                   st.floats(-12.0, 12.0), st.floats(-15.0, 15.0), st.floats(-6.0, 6.0),
                   st.floats(0.5, 12.0), st.floats(0.5, 3.0))


@settings(max_examples=150, deadline=None)
@given(tracks=st.lists(_TRACK, min_size=1, max_size=5), speed=st.floats(0.0, 15.0))
def test_yielding_conflicts_match_a_step_by_step_reference(tracks, speed):
    """Tracks beside the strip, oncoming, crossing and ahead: the same conflicts as the rule stepped
    through in Python. Those left out before the arrays (beside the strip at both ends of the
    prediction) are among them, so leaving them out changes nothing."""
    users = tuple(_user(kind, s, d, vs=vs, vd=vd, size=(length, width))
                  for kind, s, d, vs, vd, length, width in tracks)
    gen = YieldingGenerator(BODY_FRONT, REAR, WIDTH)
    context = _context(*users, speed=speed)
    found = gen._conflicts(context, users)
    assert found == pytest.approx(_reference_conflicts(context, users, gen), abs=1e-9)


def test_yielding_leaves_out_only_tracks_beside_the_strip_throughout():
    """An oncoming car in its own lane is left out; one drifting across the strip between two
    steps of the prediction, or entering it at the last, is not."""
    gen = YieldingGenerator(BODY_FRONT, REAR, WIDTH)
    hi = 0.5 * WIDTH + gen.settings.lateral_margin_m
    t_last = 5.0
    from constraints.yielding import _may_enter
    assert not _may_enter(_user("car", 90.0, 3.5, vs=-9.0), t_last, -hi, hi)
    # Enters the strip only at the last step: kept.
    edge = hi + 0.9 - 1e-3
    assert _may_enter(_user("car", 90.0, edge + 0.4 * t_last, vd=-0.4), t_last, -hi, hi)
    # From beside the strip on the right to beside it on the left: kept (it may cross it).
    assert _may_enter(_user("car", 90.0, -6.0, vd=3.0), t_last, -hi, hi)


def test_a_pass_keeps_its_clearance_and_none_against_oncoming_traffic():
    bike = _user("bicycle", 70.0, -1.0, vs=3.0, size=(1.8, 0.6))
    env = PassingGenerator(BODY_FRONT, REAR, WIDTH).generate(_context(bike))
    lo = env.at(70.0)[0][0]
    assert lo == pytest.approx(-1.0 + 0.3 + 1.5)  # the cyclist's flank plus 1.5 m
    oncoming = _user("car", 100.0, 3.5, vs=-9.0)
    assert PassingGenerator(BODY_FRONT, REAR, WIDTH).generate(
        _context(bike, traffic="bi", oncoming=(oncoming,))) is None
    fast = _user("car", 70.0, 0.0, vs=9.0)
    assert PassingGenerator(BODY_FRONT, REAR, WIDTH).generate(_context(fast)) is None


@pytest.mark.parametrize("kappa", [0.01, 0.05, 0.1])
def test_the_curve_speed_is_the_lateral_acceleration_limit(kappa):
    path = ReferencePath([PathSegment(60.0, 0.0), PathSegment(100.0, kappa)])
    road = Road(path)
    env = LateralAccelerationGenerator().generate(_context(road=road))
    on_curve = env.s_m[env.s_m >= 61.0]
    assert np.allclose(env.at(on_curve)[3], math.sqrt(3.0 / kappa))
    # Already at the curve's start, between knots.
    assert env.at(60.0)[3][0] == pytest.approx(math.sqrt(3.0 / kappa))
    assert np.isinf(env.at(55.0)[3][0])
    assert LateralAccelerationGenerator().generate(_context(road=Road(ReferencePath.straight(200.0)))) is None


class _Fixed:
    def __init__(self, name, envelope, hard):
        self.name, self.envelope, self.hard = name, envelope, hard

    def generate(self, context):
        return self.envelope


@pytest.mark.parametrize(("soft", "expected"), [
    ((-1.5, 0.0), (2.2, 4.2)),   # a soft corridor away from the gap: the window nearest it
    ((-1.0, 2.25), (2.2, 4.2)),  # narrowed to 0.05 m of the gap: widened to the body
    ((2.5, 4.9), (2.5, 4.9)),    # wide enough inside the gap: kept
])
def test_soft_bounds_never_squeeze_the_body_out_of_a_hard_gap(soft, expected):
    gap = Envelope.constant(50.0, 80.0, 2.2, 5.0, 0.0, np.inf, "gap")
    preference = Envelope.constant(50.0, 80.0, *soft, 0.0, np.inf, "soft")
    aggregator = ConstraintAggregator([_Fixed("gap", gap, True), _Fixed("soft", preference, False)],
                                      min_corridor_m=2.0)
    lo, hi, _vlo, _vhi = aggregator.aggregate(_context()).at(60.0)
    assert (lo[0], hi[0]) == pytest.approx(expected)


@pytest.mark.parametrize("soft", [(-1.5, 0.0), (-1.0, 2.25), (2.5, 4.9), (4.0, 3.0), (-np.inf, 2.5),
                                  (3.0, np.inf)])
def test_a_constant_hard_gap_repairs_as_the_same_gap_spread_over_knots(soft):
    # The aggregator reads constant hard bounds as two numbers; a hard envelope that is not
    # constant (here it changes only past the horizon's end, 100 m) goes through the bounds
    # spread over the grid. At every knot of the horizon the two hold the same gap, so the
    # repaired corridors must be the same to the bit.
    constant = Envelope.constant(50.0, 80.0, 2.2, 5.0, 0.0, np.inf, "gap")
    spread = Envelope([50.0, 100.0, 150.0], [2.2] * 3, [5.0, 5.0, 5.1], [0.0] * 3, [np.inf] * 3,
                      source="gap")
    assert spread.constant_bounds() is None
    preference = Envelope([50.0, 80.0], [soft[0]] * 2, [soft[1]] * 2, [0.0] * 2, [np.inf] * 2,
                          source="soft")
    results = [ConstraintAggregator([_Fixed("gap", hard, True), _Fixed("soft", preference, False)],
                                    min_corridor_m=2.0).aggregate(_context())
               for hard in (constant, spread)]
    np.testing.assert_array_equal(results[0].s_m, results[1].s_m)
    np.testing.assert_array_equal(results[0].stacked_bounds, results[1].stacked_bounds)
    assert results[0].flags == results[1].flags
