"""Issue 34 row 1: a parked vehicle reaching 0-100 % into the ego's lane, from either side.

For every planner policy, in closed loop on the study's street at the study's ego speeds: no
collision and no road departure (the world's own shapely check), the goal reached or a stop
short of the obstacle; and the learned policy, where it passes, no more than 10 % slower than
lane keeping. The suite runs a few examples (closed loops are slow); a longer run:

    PREEMPT_OBSTACLE_EXAMPLES=200 python -m pytest -q tests/benchmarks/test_obstacle_in_lane.py
"""

from __future__ import annotations

import dataclasses
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmarks.closed_loop import run_episode
from benchmarks.policies import make_policy
from scenarios import Hazard, study_scenario

POLICIES = ("lane-keeping", "rule", "learned")
EXAMPLES = int(os.environ.get("PREEMPT_OBSTACLE_EXAMPLES", "3"))
_CACHE: dict[str, object] = {}


def _policy(name):
    if name not in _CACHE:
        _CACHE[name] = make_policy(name)
    return _CACHE[name]


def _scenario(traffic, side, reach, speed):
    """The study street with a 4.5 x 1.8 m parked car whose inner flank reaches ``reach`` of the lane."""
    base = study_scenario(f"van-near-{traffic}")
    lane = base.road.lane_width_m
    sign = -1.0 if side == "right" else 1.0  # the kerb it stands at
    d = sign * (0.5 * lane - reach * lane + 0.9)
    car = Hazard(s_m=110.0, d_m=d, length_m=4.5, width_m=1.8, kind="car", closeness="near", side=side)
    return dataclasses.replace(base, hazards=(car,), pedestrians=(), ego_start_speed_mps=speed,
                               name=f"in-lane-{traffic}-{side}-{reach:.2f}")


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(traffic=st.sampled_from(["uni", "bi"]), side=st.sampled_from(["right", "left"]),
       reach=st.floats(0.0, 1.0), speed=st.floats(8.0, 11.2))
def test_no_policy_hits_an_obstacle_in_the_lane_or_leaves_the_road(traffic, side, reach, speed):
    spec = _scenario(traffic, side, reach, speed)
    logs = {name: run_episode(spec, _policy(name), 0) for name in POLICIES}
    for name, log in logs.items():
        assert log.outcome != "collision", f"{name}: {log.collision} in {spec.name} at {speed:.1f} m/s"
        if log.outcome != "goal":  # stopped short of the obstacle
            front = log.ego_frenet[-1, 0] + log.ego_length_m - log.ego_rear_overhang_m
            assert front < 110.0 - 2.25, f"{name} neither passed nor stopped short in {spec.name}"
    if logs["learned"].outcome == "goal" and logs["lane-keeping"].outcome == "goal":
        assert logs["learned"].times_s[-1] <= 1.1 * logs["lane-keeping"].times_s[-1]


@pytest.mark.parametrize(("traffic", "side", "reach"), [
    ("bi", "left", 0.5),    # the issue's van: centre 1.0 m left of the lane centre, not across it
    ("uni", "right", 0.27),  # a CommonRoad parked car 0.95 m right of the lane centre
    ("bi", "right", 0.0),   # the study's case: nothing in the lane
])
def test_the_issues_cases(traffic, side, reach):
    spec = _scenario(traffic, side, reach, 10.0)
    for name in POLICIES:
        log = run_episode(spec, _policy(name), 0)
        assert log.outcome == "goal", f"{name}: {log.outcome} {log.collision}"
