"""Metrics: the Wilson interval against SciPy, histogram quantiles, per-policy summaries."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from benchmarks.metrics import (
    cycle_time_histogram,
    format_summary_table,
    histogram_quantile_ms,
    summarize_by_policy,
    wilson_interval,
)
from preempt_base import InvalidInputError


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 2000), st.data())
def test_wilson_matches_scipy(trials, data):
    k = data.draw(st.integers(0, trials))
    reference = binomtest(k, trials).proportion_ci(0.95, method="wilson")
    low, high = wilson_interval(k, trials)
    assert low == pytest.approx(reference.low, abs=1e-9)
    assert high == pytest.approx(reference.high, abs=1e-9)
    assert low <= k / trials <= high


def test_wilson_rejects_bad_counts():
    with pytest.raises(InvalidInputError, match="0 <= successes <= trials"):
        wilson_interval(5, 3)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_histogram_quantiles_follow_numpy():
    rng = np.random.default_rng(0)
    times = rng.lognormal(np.log(1e-3), 0.4, 5000)
    hist = cycle_time_histogram(times)
    for q in (0.5, 0.99):
        exact = np.quantile(times, q) * 1e3
        assert histogram_quantile_ms(hist, q) == pytest.approx(exact, rel=0.05)


def test_summary_counts_and_table():
    records = [
        {"policy": "a", "pedestrian_emerged": True, "collision": "pedestrian", "outcome": "collision",
         "travel_time_s": float("nan"), "cycle_time_histogram": {"100": 3}},
        {"policy": "a", "pedestrian_emerged": True, "collision": None, "outcome": "goal",
         "travel_time_s": 10.0},
        {"policy": "b", "pedestrian_emerged": False, "collision": "hazard", "outcome": "collision",
         "travel_time_s": 12.0},
    ]
    summary = summarize_by_policy(records)
    assert summary["a"].pedestrian_collision_rate == 0.5
    assert summary["a"].mean("travel_time_s") == 10.0
    assert summary["b"].hazard_collisions == 1 and np.isnan(summary["b"].pedestrian_collision_rate)
    table = format_summary_table(summary)
    assert "| a | 2 | 2 | 0.500 [" in table and "| b | 1 | 0 | n/a |" in table


def test_summary_order_follows_the_given_policy_order():
    records = [{"policy": p, "outcome": "goal"} for p in ("human", "x", "learned", "lane-keeping")]
    assert list(summarize_by_policy(records, order=("lane-keeping", "learned", "human"))) == [
        "lane-keeping", "learned", "human", "x"]
