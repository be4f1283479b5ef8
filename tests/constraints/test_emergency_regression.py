"""Closed-loop regression: the rule policy creeping up to the pedestrian of three-hazards, seed 34.

Before the fix the generator's 1 m stop margin made the stop look impossible at t = 22.1 s, it
asked for a swerve no car makes at 2 m/s, and the MPC accelerated into the pedestrian.
"""

from __future__ import annotations

from benchmarks import ClosedLoopSettings, PlannerPolicy, run_episode
from scenarios import family_scenario


def test_rule_policy_stops_short_of_the_pedestrian():
    spec = family_scenario("three-hazards")  # the unjittered scene of the issue
    log = run_episode(spec, PlannerPolicy("rule"), 34, ClosedLoopSettings(perception_latency_s=0.3))
    assert log.pedestrian_emerged
    assert log.collision is None
    assert log.min_pedestrian_distance_m >= 0.2
