"""The stack: rule-based and emergency generators, and the embeddable Planner."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from constraints import (
    ConstraintContext,
    EmergencyGenerator,
    Envelope,
    OcclusionSpeedLimitGenerator,
    OcclusionSpeedLimitSettings,
    PedestrianObservation,
    RoadLayout,
    stopping_speed_limit_mps,
)
from planner import MpcSettings, Planner, PlannerSettings, default_generators
from preempt_base import InvalidInputError
from scenarios import Hazard, ObservedObject, study_scenario
from vehicle import VehicleParams

PARAMS = VehicleParams()


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 200.0), st.floats(1.0, 10.0), st.floats(0.0, 2.0))
def test_stopping_speed_solves_reaction_plus_braking_distance(d, a, tr):
    v = float(stopping_speed_limit_mps(d, a, tr))
    # Independent reference: root of v t_r + v^2 / (2 a) = d.
    ref = 0.0 if d == 0 else brentq(lambda x: x * tr + x * x / (2 * a) - d, 0.0, 1e3)
    assert v == pytest.approx(ref, abs=1e-7)


def _context(s=0.0, d=0.0, speed=10.0, hazards=(), pedestrians=(), oncoming=(), traffic="uni"):
    return ConstraintContext(ego_s_m=s, ego_d_m=d, ego_heading_rad=0.0, ego_speed_mps=speed,
                             layout=RoadLayout(road_type=traffic, speed_limit_mps=11.2), hazards=hazards,
                             extras={"pedestrians": pedestrians, "oncoming": oncoming})


def test_rule_limit_follows_visible_distance_and_ends_past_the_hazard():
    gen = OcclusionSpeedLimitGenerator(PARAMS.body_front_m, OcclusionSpeedLimitSettings(creep_speed_mps=1.5))
    van = Hazard(50.0, -2.55, 5.2, 2.0, "van", "near", "right")
    env = gen.generate(_context(hazards=(van,)))
    conflict = 50.0 + 2.6 + 1.0
    knots = env.s_m[env.s_m + PARAMS.body_front_m < conflict]
    expected = np.maximum(stopping_speed_limit_mps(conflict - (knots + PARAMS.body_front_m), 4.0, 0.5), 1.5)
    assert np.allclose(env.at(knots)[3], expected)
    # between knots the linear interpolation of the concave limit stays on the safe side
    s = np.array([10.3, 30.7, 45.1])
    exact = np.maximum(stopping_speed_limit_mps(conflict - (s + PARAMS.body_front_m), 4.0, 0.5), 1.5)
    assert np.all(env.at(s)[3] <= exact + 1e-12)
    assert np.isinf(env.at(conflict - PARAMS.body_front_m + 1.0)[3]).all()
    assert gen.generate(_context(s=60.0, hazards=(van,))) is None  # passed: no restriction
    assert gen.generate(_context()) is None
    with pytest.raises(InvalidInputError, match="decel_mps2 must lie in"):
        OcclusionSpeedLimitSettings(decel_mps2=-1.0)


def test_emergency_stops_when_it_can_and_swerves_when_it_cannot():
    gen = EmergencyGenerator(PARAMS.body_front_m, PARAMS.rear_overhang_m, PARAMS.width_m)
    far = PedestrianObservation(s_m=40.0, d_m=-1.5, vd_mps=1.4)
    env = gen.generate(_context(pedestrians=(far,)))
    stop_line = 40.0 - 0.3 - 1.0 - PARAMS.body_front_m
    assert env.at(stop_line + 0.5)[3][0] == pytest.approx(0.0)
    assert np.isfinite(env.lateral_upper_m).all()  # brake in a straight line
    # 11 m from the bumper at 13 m/s: no stop (11.9 m needed), but 0.5 m of swerve is feasible
    close = PedestrianObservation(s_m=11.3 + PARAMS.body_front_m, d_m=-1.2, vd_mps=0.0)
    env = gen.generate(_context(speed=13.0, pedestrians=(close,)))
    lo, _hi, _, vhi = env.at(close.s_m - PARAMS.body_front_m + 0.5)
    # the right side is closed by the road edge, so the swerve passes left of it
    assert lo[0] > close.d_m and vhi[0] <= 13.0 + 1e-9
    late = PedestrianObservation(s_m=12.0, d_m=-1.2, vd_mps=1.4)  # a 2 m swerve in 0.6 s: infeasible
    env = gen.generate(_context(speed=13.0, pedestrians=(late,)))
    lo, hi, _, vhi = env.at(0.0)
    assert hi[0] - lo[0] < 3.0 and vhi[0] < 13.0  # brakes hardest in a straight line
    behind = PedestrianObservation(s_m=-5.0, d_m=0.0)
    assert gen.generate(_context(pedestrians=(behind,))) is None
    assert gen.generate(_context()) is None
    curb = PedestrianObservation(s_m=30.0, d_m=-4.0, vd_mps=0.0)  # standing well off the road
    assert gen.generate(_context(pedestrians=(curb,))) is None


def test_emergency_does_not_swerve_into_oncoming_car():
    gen = EmergencyGenerator(PARAMS.body_front_m, PARAMS.rear_overhang_m, PARAMS.width_m)
    ped = PedestrianObservation(s_m=12.0, d_m=-1.2, vd_mps=1.4)
    car = ObservedObject("oncoming", 0, 0.0, 0.0, 25.0, 3.5, 9.0, -9.0, 0.0, 4.7, 1.85)
    env = gen.generate(_context(speed=13.0, pedestrians=(ped,), oncoming=(car,), traffic="bi"))
    lo, hi, _, _vhi = env.at(12.0 - PARAMS.body_front_m + 0.5)
    assert hi[0] - lo[0] < 3.0  # no swerve: braking in its lane
    # hardest braking: below the current speed now, zero at the pedestrian's near edge
    assert env.at(0.0)[3][0] < 13.0
    assert env.at(12.0 - 0.3 - PARAMS.body_front_m)[3][0] == pytest.approx(0.0, abs=1e-6)


class _FixedSpeedCap:
    """A user generator: caps the speed over the horizon."""

    name = "user-cap"

    def generate(self, context):
        return Envelope([context.ego_s_m, context.s_end_m], [-np.inf] * 2, [np.inf] * 2, [0.0] * 2, [6.0] * 2,
                        source=self.name)


@pytest.mark.parametrize("policy", ["lane-keeping", "rule", "learned"])
def test_planner_reports_every_intermediate(policy):
    spec = study_scenario("van-near-uni")
    planner = Planner(spec.road, [*default_generators(PARAMS, policy), _FixedSpeedCap()], PARAMS,
                      PlannerSettings(mpc=MpcSettings(horizon_steps=20)))
    state = np.array([80.0, 0.0, 0.0, 10.0, 0.0])
    hazard = spec.hazards[0]
    seen = [ObservedObject("hazard", 0, hazard.s_m, hazard.d_m, hazard.s_m, hazard.d_m, 0, 0, 0,
                           hazard.length_m, hazard.width_m)]
    result = planner.plan(state, seen)
    assert set(result.envelopes) == {g.name for g in planner.generators}
    assert result.envelopes["user-cap"] is not None
    assert result.aggregate.is_valid()
    assert result.aggregate.speed_upper_mps.max() <= 6.0  # the user's generator took part
    assert result.plan.states.shape == (21, 5) and result.first_input.shape == (2,)
    assert result.frenet_state[0] == pytest.approx(80.0)
    assert set(result.timings_s) == {"perception", "generators", "mpc", "total"}
    if policy == "learned":
        assert result.envelopes["learned-hazards"] is not None
    if policy == "rule":
        assert result.envelopes["occlusion-speed-limit"] is not None


def test_only_hazards_next_to_the_ego_lane_shape_learned_envelopes():
    spec = study_scenario("van-near-bi")
    planner = Planner(spec.road, default_generators(PARAMS, "lane-keeping"), PARAMS,
                      PlannerSettings(mpc=MpcSettings(horizon_steps=10)))
    near = ObservedObject("hazard", 0, 0, 0, 60.0, -2.55, 0, 0, 0, 5.2, 2.0)
    across = ObservedObject("hazard", 1, 0, 0, 70.0, 6.8, 0, 0, 0, 9.0, 2.5)  # beyond the oncoming lane
    context = planner.context(np.array([20.0, 0.0, 0.0, 10.0, 0.0]), [near, across])
    assert [h.s_m for h in context.hazards] == [60.0]
    assert [h.s_m for h in context.extras["all_hazards"]] == [60.0, 70.0]


def test_inset_road_limits_keep_the_body_off_the_curb_line():
    from planner import InsetRoadLimits

    env = InsetRoadLimits(0.15).generate(_context())
    assert env.lateral_lower_m[0] == pytest.approx(-1.75 + 0.15)
    assert env.lateral_upper_m[0] == pytest.approx(-1.75 + 7.0 - 0.15)
    with pytest.raises(InvalidInputError, match="margin_m must lie in"):
        InsetRoadLimits(-0.1)
