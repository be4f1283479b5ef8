"""Closed loop: reproducibility, no peeking, logs, and robustness over random episodes."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from benchmarks import (
    EGO_COLUMNS,
    OBJECT_COLUMNS,
    ClosedLoopSettings,
    HumanPolicy,
    PlannerPolicy,
    episode_metrics,
    make_policy,
    run_episode,
    write_episode_log,
)
from preempt_base import InvalidInputError
from scenarios import FAMILIES, family_scenario

SHORT = ClosedLoopSettings(max_duration_s=6.0)


@pytest.fixture(scope="module")
def lane_keeping():
    return make_policy("lane-keeping")


def _near_spec(family="van-near-uni", start_gap_m=45.0):
    spec = family_scenario(family)
    return replace(spec, ego_start_s_m=spec.hazards[0].s_m - start_gap_m)


@pytest.mark.parametrize("policy_name", ["lane-keeping", "human"])
def test_episode_is_bit_for_bit_reproducible(policy_name, lane_keeping):
    policy = lane_keeping if policy_name == "lane-keeping" else HumanPolicy()
    spec = _near_spec()
    seed = next(s for s in range(50) if _emerges(spec, s))
    a = run_episode(spec, policy, seed, SHORT)
    b = run_episode(spec, policy, seed, SHORT)
    assert a.pedestrian_emerged and a.n_steps > 20
    for name in ("ego_states", "ego_frenet", "applied_inputs", "envelope_bounds"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    for key in OBJECT_COLUMNS:
        assert np.array_equal(a.objects[key], b.objects[key])
    assert (a.outcome, a.collision) == (b.outcome, b.collision)


def _emerges(spec, seed):
    from scenarios import World

    return World(spec, seed).pedestrian_will_emerge


def test_hidden_pedestrian_never_changes_the_plan(lane_keeping):
    """No peeking: with a pedestrian who stays hidden, the drive equals the drive without one
    until the moment the pedestrian first becomes visible."""
    spec = _near_spec("truck-near-uni", 60.0)
    seed = next(s for s in range(50) if not _emerges(spec, s))
    with_ped = run_episode(spec, lane_keeping, seed, ClosedLoopSettings(max_duration_s=8.0))
    without = run_episode(replace(spec, pedestrians=()), lane_keeping, seed,
                          ClosedLoopSettings(max_duration_s=8.0))
    ped = with_ped.objects["kind"] == "pedestrian"
    seen_steps = with_ped.objects["step"][ped & (with_ped.objects["visible"] == 1)]
    first_seen = int(seen_steps.min()) if seen_steps.size else with_ped.n_steps
    assert first_seen > 40  # a long stretch during which the pedestrian is hidden
    n = min(first_seen, without.n_steps)
    assert np.array_equal(with_ped.ego_states[:n], without.ego_states[:n])
    assert np.array_equal(with_ped.applied_inputs[: n - 1], without.applied_inputs[: n - 1])


def test_rule_policy_slows_before_hazard_and_learned_moves_away():
    spec = _near_spec("truck-near-uni", 50.0)
    seed = next(s for s in range(50) if not _emerges(spec, s))
    logs = {name: run_episode(spec, make_policy(name), seed, ClosedLoopSettings(max_duration_s=12.0))
            for name in ("lane-keeping", "rule", "learned")}
    at = {name: episode_metrics(log)["hazard_passing_speed_mps"] for name, log in logs.items()}
    assert at["rule"] < at["lane-keeping"] - 2.0
    s_h = spec.hazards[0].s_m
    d_at = {name: float(np.interp(s_h, log.ego_s_m, log.ego_d_m)) for name, log in logs.items()}
    assert d_at["learned"] > d_at["lane-keeping"] + 0.3  # keeps away from the hazard
    for log in logs.values():
        assert log.collision is None


def test_episode_log_files_follow_the_schema(tmp_path, lane_keeping):
    log = run_episode(_near_spec(), lane_keeping, 3, ClosedLoopSettings(max_duration_s=2.0))
    files = write_episode_log(log, tmp_path / "csv")
    with (tmp_path / "csv" / "ego.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == EGO_COLUMNS and len(rows) == log.n_steps + 1
    assert float(rows[5][EGO_COLUMNS.index("x_m")]) == log.ego_states[4, 0]  # exact round trip
    with (tmp_path / "csv" / "objects.csv").open() as handle:
        objects = list(csv.DictReader(handle))
    assert {o["kind"] for o in objects} == {"van", "pedestrian"}
    assert len(objects) == 2 * log.n_steps
    header = json.loads((tmp_path / "csv" / "episode.json").read_text())
    assert header["ego_width_m"] == log.ego_width_m and header["policy"] == "lane-keeping"
    assert len(files) == 3
    pq = pytest.importorskip("pyarrow.parquet", reason="the Parquet log needs the 'parquet' extra")

    write_episode_log(log, tmp_path / "pq", "parquet")
    table = pq.read_table(tmp_path / "pq" / "ego.parquet")
    assert table.column_names == list(EGO_COLUMNS)
    assert np.array_equal(table.column("speed_mps").to_numpy(), log.ego_states[:, 3])
    with pytest.raises(InvalidInputError, match=r"fmt must be one of \['csv', 'parquet', 'mcap'\], got"):
        write_episode_log(log, tmp_path, "xlsx")


def test_random_jittered_episodes_finish():
    """Random variations, jittered as in the benchmark (and every other family), run to an
    outcome without an exception."""
    human = HumanPolicy()
    outcomes = []
    for variation in range(20):
        trigger = "aimed" if variation % 2 else "tta"
        spec = family_scenario("random", variation, seed=variation, trigger=trigger)
        spec = replace(spec, ego_start_s_m=max(spec.hazards[0].rear_s_m - 30.0, 0.0))
        log = run_episode(spec, human, variation, ClosedLoopSettings(max_duration_s=5.0))
        metrics = episode_metrics(log)
        assert metrics["outcome"] in ("goal", "collision", "timeout")
        outcomes.append(metrics["outcome"])
    assert len(outcomes) == 20
    for family in FAMILIES:
        spec = family_scenario(family, 1)
        assert spec.hazards and spec.pedestrians


def test_planner_policy_requires_reset_and_known_names():
    with pytest.raises(InvalidInputError, match="call reset"):
        PlannerPolicy("lane-keeping").act(np.zeros(5), [], 0.0)
    with pytest.raises(InvalidInputError, match=r"unknown policy 'reckless'; choose one of"):
        make_policy("reckless")
    with pytest.raises(InvalidInputError, match="unknown scenario family"):
        family_scenario("moon-base")


def test_perception_latency_delays_the_reaction_by_whole_steps(lane_keeping):
    spec = _near_spec("van-near-uni", 40.0)
    seed = next(s for s in range(50) if _emerges(spec, s))
    prompt = run_episode(spec, lane_keeping, seed, ClosedLoopSettings(max_duration_s=6.0))
    late = run_episode(spec, lane_keeping, seed, ClosedLoopSettings(max_duration_s=6.0,
                                                                   perception_latency_s=0.3))
    ped = prompt.objects["kind"] == "pedestrian"
    first_seen = int(prompt.objects["step"][ped & (prompt.objects["visible"] == 1)].min())
    # identical until the prompt policy first reacts to the pedestrian, different afterwards
    assert np.array_equal(prompt.applied_inputs[:first_seen], late.applied_inputs[:first_seen])
    n = min(prompt.n_steps, late.n_steps) - 1
    assert not np.array_equal(prompt.applied_inputs[first_seen:n], late.applied_inputs[first_seen:n])
    with pytest.raises(InvalidInputError, match="perception_latency_s must lie in"):
        ClosedLoopSettings(perception_latency_s=-0.1)


# Overrunning cycles are counted and reported (issue 34, row 7) ------------------------------
@pytest.mark.parametrize(("times", "period", "count"), [
    ([0.05, 0.1, 0.1001, float("nan"), 0.3], 0.1, 2), ([], 0.1, 0), ([float("nan")] * 3, 0.1, 0),
    ([0.02] * 5, 0.01, 5),
])
def test_cycle_overruns_counts_cycles_longer_than_the_period(times, period, count):
    from benchmarks.metrics import cycle_overruns

    assert cycle_overruns(np.array(times), period) == count


def test_an_overrunning_planner_is_counted_in_the_metrics_and_warned_about(monkeypatch, caplog,
                                                                           lane_keeping):
    import logging
    import time
    from types import SimpleNamespace

    import benchmarks.closed_loop as closed_loop

    clock = iter(np.arange(0.0, 1e4, 0.15))  # each reading 150 ms after the last: every cycle overruns
    monkeypatch.setattr(closed_loop, "time", SimpleNamespace(perf_counter=lambda: float(next(clock)),
                                                             process_time=time.process_time))
    with caplog.at_level(logging.WARNING, logger="benchmarks.closed_loop"):
        log = run_episode(_near_spec(), lane_keeping, 0, replace(SHORT, max_duration_s=2.0))
    metrics = episode_metrics(log)
    planned = int(np.isfinite(log.cycle_times_s).sum())
    assert planned > 0 and metrics["cycle_overruns"] == planned
    assert any(f"{planned} of {planned} planner cycles overran the 100 ms control period" in m
               for m in caplog.messages)


def test_a_timely_planner_has_no_overruns(monkeypatch, lane_keeping):
    import time
    from types import SimpleNamespace

    import benchmarks.closed_loop as closed_loop

    clock = iter(np.arange(0.0, 1e4, 0.001))
    monkeypatch.setattr(closed_loop, "time", SimpleNamespace(perf_counter=lambda: float(next(clock)),
                                                             process_time=time.process_time))
    log = run_episode(_near_spec(), lane_keeping, 0, replace(SHORT, max_duration_s=2.0))
    assert episode_metrics(log)["cycle_overruns"] == 0
def test_benchmark_episodes_of_chosen_families_cycle_through_them():
    from benchmarks.closed_loop_benchmark import benchmark_episodes

    episodes = benchmark_episodes(6, ["learned", "learned-chained"], base_seed=10,
                                  families=["parked-row", "van-near-uni"])
    assert [(e.family, e.variation, e.seed) for e in episodes[::2]] == [
        ("parked-row", 0, 10), ("van-near-uni", 0, 11), ("parked-row", 1, 12),
        ("van-near-uni", 1, 13), ("parked-row", 2, 14), ("van-near-uni", 2, 15)]
    assert {e.policy for e in episodes} == {"learned", "learned-chained"}


@pytest.mark.parametrize(("families", "message"), [([], "at least one"), (["nope"], "nope")])
def test_benchmark_episodes_refuse_bad_families(families, message):
    from benchmarks.closed_loop_benchmark import benchmark_episodes
    from preempt_base import InvalidInputError

    with pytest.raises(InvalidInputError, match=message):
        benchmark_episodes(2, ["learned"], families=families)


@pytest.mark.parametrize(("hold", "message"), [
    (0.15, r"input_hold_s must be a whole number of control periods \(0.1 s\), got 0.15 s"),
    (-0.1, r"input_hold_s must lie in"),
])
def test_an_input_hold_that_is_not_whole_periods_is_refused(hold, message):
    from benchmarks.closed_loop import ClosedLoopSettings

    with pytest.raises(InvalidInputError, match=message):
        ClosedLoopSettings(input_hold_s=hold)


@pytest.mark.parametrize(("grid", "source", "hold"), [
    (0.2, "x.xml", 0.2), (0.3, "x.xml", 0.3), (0.1, "x.xml", 0.0), (0.25, "x.xml", 0.0), (0.2, "", 0.0),
])
def test_a_file_grid_of_whole_periods_is_held(grid, source, hold):
    from benchmarks.closed_loop import ClosedLoopSettings, file_input_hold_s

    class Spec:
        time_step_s = grid
        source_path = source

    assert file_input_hold_s(Spec()) == pytest.approx(hold)
    settings = ClosedLoopSettings(input_hold_s=file_input_hold_s(Spec()))
    assert settings.hold_periods == max(1, round(hold / 0.1))
