"""Closed-loop cycle timing: the table's figures and the paused garbage collector."""

from __future__ import annotations

import gc

import pytest

import benchmarks.closed_loop_benchmark as closed_loop_benchmark
from benchmarks import format_cycle_timing, time_planner_cycles
from preempt_base import InvalidInputError

POLICIES = ("lane-keeping", "learned")


@pytest.fixture(scope="module")
def timings():
    return time_planner_cycles(POLICIES, families=("van-near-uni",), seeds=(0,), warmup_cycles=5)


def test_one_episode_per_policy_is_timed_with_the_collector_restored(timings):
    assert gc.isenabled()
    assert tuple(t.policy for t in timings) == POLICIES
    for timing in timings:
        assert timing.cycles > 50
        assert 0.0 < timing.median_ms <= timing.p99_ms <= timing.max_ms
        # The planner leaves no reference cycles, so pausing the collector hid none of its work.
        assert timing.cyclic_garbage == 0, timing.policy
    table = format_cycle_timing(timings)
    assert "garbage collector is paused" in table
    assert "found after the episodes: lane-keeping 0, learned 0." in table


class _Cyclic:
    def __init__(self) -> None:
        self.me = self


def test_reference_cycles_left_by_an_episode_are_counted(monkeypatch):
    def leaky_episode(spec, policy, seed, settings):
        for _ in range(7):
            _Cyclic()
        return "log"

    monkeypatch.setattr(closed_loop_benchmark, "run_episode", leaky_episode)
    log, garbage = closed_loop_benchmark._run_collector_paused(None, None, 0)
    assert log == "log"
    # Each instance is two objects in the cycle: the instance and its attribute dict.
    assert garbage >= 7
    assert gc.isenabled()


@pytest.mark.parametrize("enabled_before", [True, False])
def test_collector_state_is_restored_when_an_episode_raises(monkeypatch, enabled_before):
    def failing_episode(spec, policy, seed, settings):
        assert not gc.isenabled()
        raise InvalidInputError("episode failed")

    monkeypatch.setattr(closed_loop_benchmark, "run_episode", failing_episode)
    if not enabled_before:
        gc.disable()
    try:
        with pytest.raises(InvalidInputError, match="episode failed"):
            closed_loop_benchmark._run_collector_paused(None, None, 0)
        assert gc.isenabled() is enabled_before
    finally:
        gc.enable()


def test_a_policy_without_a_planner_is_refused():
    with pytest.raises(InvalidInputError, match="no planner to time"):
        time_planner_cycles(("human",), families=("van-near-uni",), seeds=(0,))
