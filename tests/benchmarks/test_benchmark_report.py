"""The benchmark runner and report: latency once, distinct episodes, triggers, Pareto, ablations."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from benchmarks import TIMING_FIELDS, HumanPolicy, PlannerPolicy, make_policy, run_closed_loop_benchmark
from benchmarks.closed_loop_benchmark import (
    BenchmarkEpisodeRunner,
    episode_latency_s,
    episode_scenario,
    rule_pareto,
)
from benchmarks.policies import ABLATION_POLICIES, RULE_GRID, rule_grid_policy
from benchmarks.sweep import EpisodeSpec
from constraints import ConstraintContext, RoadLayout
from preempt_base import InvalidInputError
from scenarios import study_scenario


def test_human_perception_latency_is_applied_once():
    assert episode_latency_s(HumanPolicy(), 0.3) == 0.0  # its reaction time covers perception
    assert episode_latency_s(PlannerPolicy("lane-keeping"), 0.3) == 0.3
    record = BenchmarkEpisodeRunner()(EpisodeSpec("van-near-uni", 0, "human", 3))
    assert record["perception_latency_s"] == 0.0


def _strip(record):
    return {k: v for k, v in record.items() if k not in TIMING_FIELDS}


def test_jittered_episodes_give_distinct_reproducible_records():
    runner = BenchmarkEpisodeRunner(emergence=1.0)
    records = [_strip(runner(EpisodeSpec("van-far-bi", 0, "human", seed))) for seed in (0, 1, 2)]
    fingerprints = {(r["travel_time_s"], r["min_pedestrian_distance_m"], r["distance_m"]) for r in records}
    assert len(fingerprints) == 3
    again = _strip(runner(EpisodeSpec("van-far-bi", 0, "human", 1)))
    assert json.dumps(again, sort_keys=True) == json.dumps(records[1], sort_keys=True)


def test_runner_applies_trigger_and_emergence_to_every_pedestrian():
    runner = BenchmarkEpisodeRunner(trigger="aimed", emergence=1.0)
    spec = episode_scenario(EpisodeSpec("three-hazards", 0, "learned", 5), runner)
    assert all(p.trigger == "aimed" and p.emergence_probability == 1.0 for p in spec.pedestrians)
    with pytest.raises(InvalidInputError, match="trigger must be one of"):
        BenchmarkEpisodeRunner(trigger="never")
    with pytest.raises(InvalidInputError, match="emergence must lie in"):
        BenchmarkEpisodeRunner(emergence=2.0)


def _record(policy, seed, hit, time):
    return {"policy": policy, "family": "f", "variation": 0, "seed": seed, "scenario": "s",
            "pedestrian_emerged": True, "collision": "pedestrian" if hit else None,
            "min_pedestrian_distance_m": 0.0 if hit else 3.0,
            "outcome": "collision" if hit else "goal", "travel_time_s": math.nan if hit else time}


def test_rule_pareto_front_and_best_point():
    # g00: 2/4 collisions, 10 s; g01: 1/4, 12 s; g02: 1/4, 15 s (dominated); g03: 0/4, 20 s
    spec = {0: (2, 10.0), 1: (1, 12.0), 2: (1, 15.0), 3: (0, 20.0)}
    records = [_record(rule_grid_policy(i), s, s < hits, t)
               for i, (hits, t) in spec.items() for s in range(4)]
    points, best = rule_pareto(records)
    front = {p.policy for p in points if p.on_front}
    assert front == {"rule-g00", "rule-g01", "rule-g03"}
    assert best == "rule-g03"
    assert [p.policy for p in points] == ["rule-g00", "rule-g01", "rule-g02", "rule-g03"]  # by time
    with pytest.raises(InvalidInputError, match="no rule-grid records"):
        rule_pareto([_record("learned", 0, False, 1.0)])


def test_rule_grid_policies_carry_their_parameters():
    assert len(RULE_GRID) >= 8
    policy = make_policy(rule_grid_policy(5))
    rule = next(g for g in policy.generators if g.name == "occlusion-speed-limit")
    assert rule.settings == RULE_GRID[5]


def _learned_envelope(policy_name):
    spec = study_scenario("van-near-uni")
    policy = make_policy(policy_name)  # no Planner (and no MPC build): the generators only
    h = spec.hazards[0]
    context = ConstraintContext(ego_s_m=h.s_m - 30.0, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=10.0,
                                layout=RoadLayout.from_road(spec.road), road=spec.road,
                                hazards=(h,))
    generator = next(g for g in policy.generators if g.name == "learned-hazards")
    return generator, generator.generate(context)


def test_ablations_keep_only_their_part_of_the_learned_envelope():
    _gen, full = _learned_envelope("learned")
    lateral_gen, lateral = _learned_envelope("learned-lateral-only")
    speed_gen, speed = _learned_envelope("learned-speed-only")
    assert np.isfinite(full.speed_upper_mps).any() and np.isfinite(full.lateral_lower_m).any()
    assert np.isinf(lateral.speed_upper_mps).all()
    np.testing.assert_array_equal(lateral.lateral_lower_m, full.lateral_lower_m)
    assert np.isinf(speed.lateral_lower_m).all() and np.isinf(speed.lateral_upper_m).all()
    np.testing.assert_array_equal(speed.speed_upper_mps, full.speed_upper_mps)
    assert lateral_gen.provides_lateral_reference and not speed_gen.provides_lateral_reference
    for name in ("lane-keeping", "rule", "learned"):
        assert not any(g.name == "emergency" for g in make_policy(f"{name}-no-emergency").generators)
    assert {"learned-ksigma-0.5", "learned-ksigma-2", "learned-clearance-1", "learned-clearance-2.5"} \
        <= set(ABLATION_POLICIES)


def test_benchmark_runs_both_triggers_into_their_folders(tmp_path):
    report = run_closed_loop_benchmark(tmp_path / "b", 2, ["human"], workers=1, progress=False, plots=False,
                                       triggers=("tta", "aimed"), emergence=1.0, n_boot=100)
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    for trigger in ("tta", "aimed"):
        assert (tmp_path / "b" / trigger / "episodes.jsonl").read_text().count("\n") == 2
        assert summary[trigger]["policies"]["human"]["emerged"] == 2
    assert "## Trigger `aimed`" in report.table_markdown
    with pytest.raises(InvalidInputError, match="triggers must be a non-empty subset"):
        run_closed_loop_benchmark(tmp_path / "c", 1, ["human"], triggers=("sometimes",))


def test_cli_options_reach_the_benchmark(tmp_path, capsys):
    from preempt_cli import main

    out = tmp_path / "cli"
    args = ["bench", "closed-loop", "--out", str(out), "--episodes", "1", "--policies", "human",
            "--trigger", "both", "--emergence", "1.0", "--seed", "7", "--bootstrap", "50",
            "--workers", "1", "--no-plots", "--no-progress"]
    assert main(args) == 0
    assert "## Trigger `tta`" in capsys.readouterr().out
    for trigger in ("tta", "aimed"):
        record = json.loads((out / trigger / "episodes.jsonl").read_text())
        assert (record["trigger"], record["seed"], record["pedestrian_emerged"]) == (trigger, 7, True)
