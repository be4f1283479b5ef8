"""Benchmark statistics against small hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.statistics import (
    NEAR_MISS_M,
    bootstrap_ratios,
    compare_policies,
    episode_event,
    mcnemar_exact_p,
    policy_rates,
    ratio_interval,
)
from preempt_base import InvalidInputError


@pytest.mark.parametrize(("only_a", "only_b", "expected"), [
    (1, 5, 2 * (1 + 6) / 64),     # 2 P(X <= 1), X ~ Bin(6, 1/2)
    (0, 6, 2 / 64),
    (5, 1, 2 * (1 + 6) / 64),
    (3, 3, 1.0),
    (0, 0, 1.0),
    (2, 10, 2 * (1 + 12 + 66) / 4096),
])
def test_mcnemar_exact_matches_hand_binomial_sums(only_a, only_b, expected):
    assert mcnemar_exact_p(only_a, only_b) == pytest.approx(expected)


def test_mcnemar_rejects_bad_counts():
    with pytest.raises(InvalidInputError, match="only_a must be a non-negative integer"):
        mcnemar_exact_p(-1, 2)


def test_cluster_bootstrap_of_two_clusters_matches_the_enumeration():
    """Cluster 1: baseline 2/2, candidate 0/2; cluster 2: 1/2 and 1/2. The four equally likely
    resamples give ratios inf (1,1), 3 (1,2), 3 (2,1) and 1 (2,2)."""
    clusters = ["c1", "c1", "c2", "c2"]
    ratios = bootstrap_ratios(clusters, [1, 1, 1, 0], [1, 1, 1, 1], [0, 0, 1, 0], [1, 1, 1, 1],
                              n_boot=8000, seed=3)
    assert ratios.size == 8000
    assert np.mean(np.isinf(ratios)) == pytest.approx(0.25, abs=0.02)
    assert np.mean(ratios == 3.0) == pytest.approx(0.5, abs=0.02)
    assert np.mean(ratios == 1.0) == pytest.approx(0.25, abs=0.02)
    assert ratio_interval(ratios) == (1.0, math.inf)


def test_identical_clusters_collapse_the_interval_and_clustering_widens_it():
    # 10 clusters of 10 identical episodes: baseline hits in 5 clusters, candidate in 1
    clusters = np.repeat(np.arange(10), 10)
    ea = np.repeat([1, 1, 1, 1, 1, 0, 0, 0, 0, 0], 10)
    eb = np.repeat([1, 0, 0, 0, 0, 0, 0, 0, 0, 0], 10)
    ones = np.ones(100)
    clustered = ratio_interval(bootstrap_ratios(clusters, ea, ones, eb, ones, n_boot=4000, seed=1))
    naive = ratio_interval(bootstrap_ratios(np.arange(100), ea, ones, eb, ones, n_boot=4000, seed=1))
    assert clustered[0] < naive[0]  # the 100 episodes carry the information of 10
    same = ratio_interval(bootstrap_ratios(["a"] * 4, [1, 1, 1, 0], [1] * 4, [1, 0, 0, 0], [1] * 4,
                                           n_boot=500))
    assert same == (3.0, 3.0)


def _record(policy, seed, hit=False, distance=2.0, emerged=True, scenario="s", time=10.0):
    return {"policy": policy, "family": "f", "variation": 0, "seed": seed, "scenario": scenario,
            "pedestrian_emerged": emerged, "collision": "pedestrian" if hit else None,
            "min_pedestrian_distance_m": 0.0 if hit else distance,
            "outcome": "collision" if hit else "goal", "travel_time_s": math.nan if hit else time}


def test_paired_comparison_counts_discordant_pairs_and_claims_only_above_one():
    records = []
    for seed in range(12):  # baseline hits in 6, candidate in 1 of them
        records.append(_record("base", seed, hit=seed < 6, scenario=f"s{seed % 6}"))
        records.append(_record("cand", seed, hit=seed == 0, scenario=f"s{seed % 6}", time=11.0))
    c = compare_policies(records, "base", "cand", n_boot=2000)
    assert (c.pairs, c.clusters, c.baseline_events, c.candidate_events) == (12, 6, 6, 1)
    assert (c.only_baseline, c.only_candidate) == (5, 0)
    assert c.mcnemar_p == pytest.approx(2 / 32)
    assert c.ratio == pytest.approx(6.0)
    assert c.ratio_low <= 6.0 <= c.ratio_high
    assert c.travel_time_change == pytest.approx(0.1)
    tie = compare_policies(records, "base", "base", n_boot=200)
    assert tie.ratio == 1.0 and not tie.claim


def test_near_miss_and_rates():
    assert episode_event(_record("p", 0, distance=NEAR_MISS_M - 0.01), "near_miss")
    assert not episode_event(_record("p", 0, distance=NEAR_MISS_M + 0.01), "near_miss")
    assert episode_event(_record("p", 0, hit=True), "near_miss")
    records = [_record("p", 0, hit=True), _record("p", 1, distance=0.2), _record("p", 2),
               _record("p", 3, emerged=False)]
    rates = policy_rates(records)["p"]
    assert (rates.emerged, rates.collisions, rates.near_misses) == (3, 1, 2)
    assert rates.rate("near_miss") == pytest.approx(2 / 3)
    assert rates.travel_time_s == pytest.approx(10.0)
    with pytest.raises(InvalidInputError, match="event must be one of"):
        episode_event(records[0], "crash")


def test_rare_events_do_not_make_a_claim():
    """1 collision against 0 in 10 scenarios: resamples without any event show no difference
    (ratio 1), so the lower bound stays at 1 and nothing is claimed."""
    clusters = list(range(10))
    ea = [1] + [0] * 9
    ratios = bootstrap_ratios(clusters, ea, [1] * 10, [0] * 10, [1] * 10, n_boot=2000, seed=0)
    assert set(np.unique(ratios)) <= {1.0, math.inf}
    low, high = ratio_interval(ratios)
    assert (low, high) == (1.0, math.inf)


@pytest.mark.parametrize(("hits", "claim", "plain_low"), [(12, True, math.inf), (3, False, 1.0)])
def test_zero_events_keep_their_uncertainty(hits, claim, plain_low):
    """k collisions against none in 30 single-episode scenarios. Plain resampling gives an
    interval at infinity (every resample of the candidate has rate 0); the Jeffreys draw keeps
    a finite, conservative lower bound: for 12 vs 0 about 4 (the exact 0/30 upper bound 0.116
    against the 12/30 lower bound 0.23 allows only ~2-5x), for 3 vs 0 below 1."""
    records = []
    for seed in range(30):
        records.append(_record("base", seed, hit=seed < hits, scenario=f"s{seed}"))
        records.append(_record("cand", seed, scenario=f"s{seed}"))
    c = compare_policies(records, "base", "cand", n_boot=4000)
    assert math.isinf(c.ratio)
    assert math.isfinite(c.ratio_low) and c.ratio_low < 8.0
    assert c.claim == claim
    # plain resampling: 12 vs 0 gives [inf, inf]; 3 vs 0 misses every hit in 4 % of resamples
    events = [float(i < hits) for i in range(30)]
    plain = ratio_interval(bootstrap_ratios(list(range(30)), events, [1.0] * 30, [0.0] * 30, [1.0] * 30,
                                            n_boot=2000))
    assert plain[0] == plain_low


@pytest.mark.parametrize(("collision", "distance", "expected"), [
    # (collision kind, closest pedestrian distance) -> collision, near_miss, any_collision,
    # any_collision_or_near_miss
    (None, 2.0, (False, False, False, False)),
    (None, 0.2, (False, True, False, True)),
    ("pedestrian", 0.0, (True, True, True, True)),
    ("oncoming", None, (False, False, True, True)),
    ("road_boundary", 3.0, (False, False, True, True)),
])
def test_events_of_any_road_user(collision, distance, expected):
    record = {"collision": collision, "min_pedestrian_distance_m": distance}
    events = ("collision", "near_miss", "any_collision", "any_collision_or_near_miss")
    assert tuple(episode_event(record, e) for e in events) == expected


def test_a_paired_difference_of_any_collision_keeps_the_episodes_without_a_pedestrian():
    from benchmarks.statistics import paired_event_difference

    base = [_record("a", k) for k in range(4)]
    # The candidate hits another car in episode 0, before the pedestrian walks out.
    cand = [{**_record("b", 0, emerged=False), "collision": "oncoming"},
            *(_record("b", k) for k in range(1, 4))]
    any_kind = paired_event_difference(base + cand, "a", "b", "any_collision", n_boot=50)
    pedestrian = paired_event_difference(base + cand, "a", "b", "collision", n_boot=50)
    assert (any_kind.pairs, any_kind.candidate_events) == (4, 1)
    assert (pedestrian.pairs, pedestrian.candidate_events) == (3, 0)
    with pytest.raises(InvalidInputError, match="event must be one of"):
        paired_event_difference(base + cand, "a", "b", "crash")
