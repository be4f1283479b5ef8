"""Cluster-aware statistics of the trade-off study: hand-computed cases, a reference test, and coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from benchmarks.statistics import (
    cluster_mean_interval,
    clustered_mcnemar_p,
    finished_episodes,
    paired_event_difference,
    paired_travel_time,
)
from preempt_base import InvalidInputError


def test_the_mean_is_the_mean_over_all_values():
    clusters = ["a", "a", "b", "c", "c", "c"]
    values = [1.0, 0.0, 1.0, 0.0, 0.0, 1.0]
    mean, low, high = cluster_mean_interval(clusters, values, n_boot=500)
    assert mean == pytest.approx(0.5)
    assert low <= mean <= high


@pytest.mark.parametrize(("clusters", "values"), [
    (["a", "a", "a"], [1.0, 0.0, 1.0]),          # one cluster: nothing to resample
    (["a", "b", "c"], [0.0, 0.0, 0.0]),          # every cluster alike
    (["a", "a", "b", "b"], [1.0, 0.0, 0.0, 1.0]),
])
def test_an_interval_without_between_cluster_spread_collapses(clusters, values):
    mean, low, high = cluster_mean_interval(clusters, values)
    assert low == high == mean


def test_without_values_everything_is_nan():
    assert all(math.isnan(v) for v in cluster_mean_interval([], []))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"clusters": ["a"], "values": [1.0, 2.0]}, "same length"),
    ({"clusters": ["a"], "values": [math.nan]}, "finite"),
    ({"clusters": ["a"], "values": [1.0], "n_boot": 0}, "n_boot"),
    ({"clusters": ["a"], "values": [1.0], "confidence": 1.0}, "confidence"),
])
def test_bad_input_is_refused(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        cluster_mean_interval(**kwargs)


def test_the_interval_covers_95_percent():
    """Clustered Bernoulli data with a known mean: the 95 % interval covers it in 95 % of the draws.

    600 replications tell 95 % from 99 % (standard error 0.9 points): the Jeffreys-smoothed ratio
    interval of the benchmark's report covers 99-100 %, which this bound would reject. Cluster
    probabilities are Beta(2, 8) (mean 0.2, strong within-cluster correlation) and cluster sizes
    1-12 independent of them, so the pooled mean estimates 0.2.
    """
    rng = np.random.default_rng(20261223)
    hits, reps, truth = 0, 600, 0.2
    for rep in range(reps):
        sizes = rng.integers(1, 13, size=30)
        p = rng.beta(2.0, 8.0, size=30)
        labels = np.repeat(np.arange(30), sizes)
        values = (rng.random(labels.size) < p[labels]).astype(float)
        _mean, low, high = cluster_mean_interval(labels, values, n_boot=999, seed=rep)
        hits += low <= truth <= high
    coverage = hits / reps
    assert 0.93 <= coverage <= 0.97, coverage


@pytest.mark.parametrize(("b", "c"), [(7, 2), (3, 3), (10, 1), (0, 4)])
def test_one_pair_per_cluster_is_mcnemars_test(b, c):
    """With singleton clusters the clustered statistic is McNemar's (B - C)^2 / (B + C)."""
    a_events = [True] * b + [False] * c + [True] * 5 + [False] * 6
    b_events = [False] * b + [True] * c + [True] * 5 + [False] * 6
    clusters = list(range(len(a_events)))
    expected = chi2.sf((b - c) ** 2 / (b + c), 1)
    assert clustered_mcnemar_p(clusters, a_events, b_events) == pytest.approx(expected, rel=1e-12)


def test_clustered_statistic_by_hand():
    # Cluster x: only a in 3 pairs, only b in 1 -> +2; cluster y: only a in 2 -> +2; cluster z:
    # only b in 1 -> -1. X = (2 + 2 - 1)^2 / (4 + 4 + 1) = 1.
    clusters = ["x"] * 4 + ["y"] * 3 + ["z"] * 2
    a = [True, True, True, False, True, True, False, False, False]
    b = [False, False, False, True, False, False, False, True, False]
    assert clustered_mcnemar_p(clusters, a, b) == pytest.approx(chi2.sf(1.0, 1))
    assert clustered_mcnemar_p(clusters, a, a) == 1.0


def record(policy: str, seed: int, *, scenario: str = "s", outcome: str = "goal", t: float = 10.0,
           hit: bool = False, emerged: bool = True) -> dict[str, object]:
    return {"policy": policy, "family": scenario, "variation": 0, "seed": seed, "scenario": scenario,
            "outcome": "collision" if hit else outcome, "travel_time_s": None if hit else t,
            "collision": "pedestrian" if hit else None, "pedestrian_emerged": emerged,
            "min_pedestrian_distance_m": 0.0 if hit else 2.0}


def test_travel_time_is_paired_on_episodes_both_finished():
    records = [record("base", 0, t=10.0), record("cand", 0, t=12.0),
               record("base", 1, t=20.0), record("cand", 1, hit=True),        # cand did not finish
               record("base", 2, t=30.0, scenario="u"), record("cand", 2, t=29.0, scenario="u"),
               record("base", 3, t=8.0)]                                     # cand never drove it
    paired = paired_travel_time(records, "base", "cand", n_boot=200)
    assert (paired.pairs, paired.clusters) == (2, 2)
    assert paired.difference_s == pytest.approx(0.5)   # (+2 - 1) / 2
    assert paired.baseline_mean_s == pytest.approx(20.0)
    assert paired.relative == pytest.approx(0.025)
    # The biased alternative, each policy's own finished episodes: (12 + 29)/2 - (10 + 20 + 30 + 8)/4.
    assert paired.difference_s != pytest.approx(20.5 - 17.0)


def test_event_difference_counts_pairs_where_both_saw_the_pedestrian():
    records = [record("base", 0, hit=True), record("cand", 0),
               record("base", 1, hit=True), record("cand", 1, hit=True),
               record("base", 2), record("cand", 2),
               record("base", 3, hit=True), record("cand", 3, emerged=False)]
    d = paired_event_difference(records, "base", "cand", n_boot=200)
    assert (d.pairs, d.baseline_events, d.candidate_events) == (3, 2, 1)
    assert d.difference == pytest.approx(-1 / 3)
    assert d.exact_p == pytest.approx(1.0)  # one discordant pair


def test_travel_time_on_a_given_set_of_episodes():
    records = [record("base", 0, t=10.0), record("cand", 0, t=12.0),
               record("base", 1, t=20.0), record("cand", 1, t=26.0),
               record("other", 0, t=11.0), record("other", 1, hit=True)]
    common = finished_episodes(records, "base") & finished_episodes(records, "cand") & finished_episodes(
        records, "other")
    assert common == {"s/0/0"}
    paired = paired_travel_time(records, "base", "cand", n_boot=200, episodes=common)
    assert (paired.pairs, paired.difference_s) == (1, pytest.approx(2.0))
