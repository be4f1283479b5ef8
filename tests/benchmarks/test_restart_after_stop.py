"""A restart after a stop whose first plan is far outside its corridor (``MpcSettings.untrusted_slack_m``)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.closed_loop_benchmark import BenchmarkEpisodeRunner, episode_scenario
from benchmarks.policies import make_policy
from benchmarks.sweep import EpisodeSpec

# Episodes of the closed-loop benchmark (every pedestrian walking out) in which the car waits for
# the pedestrian, and the first plan of the restart is linearised around the standing car.
RESTARTS = [("network", 13, "learned-oncoming", 136, "tta"), ("random", 157, "learned", 1157, "aimed")]


def _episode(family, variation, policy_name, seed, trigger, **mpc):
    policy = make_policy(policy_name)
    if mpc:
        policy.settings = replace(policy.settings, mpc=replace(policy.settings.mpc, **mpc))
    runner = BenchmarkEpisodeRunner(trigger=trigger, emergence=1.0)
    scenario = episode_scenario(EpisodeSpec(family, variation, policy_name, seed), runner)
    return run_episode(scenario, policy, seed, ClosedLoopSettings(perception_latency_s=0.3,
                                                                  keep_details=True))


@pytest.mark.parametrize("episode", RESTARTS, ids=lambda e: f"{e[0]}-{e[1]}-{e[4]}")
def test_a_restart_far_outside_its_corridor_starts_cold_and_reaches_the_goal(episode):
    log = _episode(*episode)
    assert log.outcome == "goal"
    slack = [float(step.plan.slack.max()) for step in log.extra["steps"]]
    # The restart's first plans are that far outside; cold starts bring the plans back in within
    # a few cycles (5 at most in these two), where trusting them kept 20 and more outside.
    assert max(slack) > 1.0
    assert sum(s > 1.0 for s in slack) <= 8


def test_linearised_around_such_a_plan_the_car_stays_outside_and_leaves_the_road():
    # What the rule prevents: trusting every plan, the random-157 restart stays metres outside
    # its corridor cycle after cycle and ends against the road's edge.
    log = _episode(*RESTARTS[1], untrusted_slack_m=1e9)
    assert log.outcome == "collision"
    slack = [float(step.plan.slack.max()) for step in log.extra["steps"]]
    assert sum(s > 1.0 for s in slack) >= 20
