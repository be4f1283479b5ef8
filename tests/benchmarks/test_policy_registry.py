"""Policies as data: the registry entry says whether a policy is benchmarked and against what."""

from __future__ import annotations

import pytest

from benchmarks.policies import (
    POLICIES,
    PlannerPolicy,
    default_benchmark_policies,
    headline_pairs,
    make_policy,
    register_policy,
)
from planner import default_generators
from preempt_base import InvalidInputError


def test_the_default_benchmark_and_its_headline_come_from_the_entries():
    assert default_benchmark_policies() == ("lane-keeping", "rule", "learned", "human")
    assert headline_pairs() == (("lane-keeping", "learned"), ("rule", "learned"), ("human", "learned"),
                                ("learned", "learned-oncoming"), ("learned", "learned-phantom"),
                                ("learned", "learned-two-way"), ("rule", "learned-two-way"),
                                ("learned", "learned-two-way-stop"), ("rule", "learned-two-way-stop"),
                                ("learned", "learned-two-way-stop-no-floor"),
                                ("rule", "learned-two-way-stop-no-floor"))
    assert not POLICIES["learned-no-emergency"].in_default_benchmark


@pytest.fixture()
def cautious():
    # A new policy reported in the benchmark: this decorator is all of it.
    @register_policy("cautious-lane-keeping", "tab:gray", in_default_benchmark=True,
                     compared_with=("lane-keeping",))
    def _cautious(params, models):
        return PlannerPolicy("cautious-lane-keeping", params,
                             generator_set=lambda p, m: default_generators(p, "lane-keeping", m))

    yield "cautious-lane-keeping"
    POLICIES.remove("cautious-lane-keeping")


def test_a_new_policy_joins_the_default_benchmark_and_its_headline(cautious):
    assert default_benchmark_policies()[-1] == cautious
    assert ("lane-keeping", cautious) in headline_pairs()
    policy = make_policy(cautious)
    assert policy.name == cautious and [g.name for g in policy.generators] == [
        g.name for g in default_generators(policy.params, "lane-keeping")]


def test_ablations_build_their_generators_without_registering_planner_sets():
    from planner import GENERATOR_SETS

    assert "learned-no-emergency" not in GENERATOR_SETS
    policy = make_policy("learned-no-emergency")
    assert "emergency" not in {g.name for g in policy.generators}


def test_a_policy_compared_with_itself_is_refused():
    with pytest.raises(InvalidInputError, match="compared_with must be a tuple of other policies' names"):
        register_policy("selfish", "k", compared_with=("selfish",))(lambda params, models: None)
