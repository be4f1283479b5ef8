"""The trade-off study's pieces: its policies, tuning layouts, rule choice, fronts and command."""

from __future__ import annotations

import pytest

from benchmarks.closed_loop_benchmark import benchmark_episodes
from benchmarks.policies import POLICIES, TRADEOFF_POLICIES, make_policy
from benchmarks.statistics import PairedTravelTime
from benchmarks.tradeoff import (
    TUNING_VARIATION_OFFSET,
    TradeoffPoint,
    beyond_front,
    choose_rule_points,
    evaluation_policies,
    front,
    policy_group,
    tradeoff_points,
    tuning_episodes,
)
from constraints import EmergencyGenerator, LearnedHazardGenerator, OwnLaneAllowanceGenerator
from constraints.move_over import MoveOverGenerator
from constraints.two_way import FreeOncomingLaneAllowance, FreeOncomingLaneGenerator, OnTwoWayRoads
from preempt_cli import main


@pytest.mark.parametrize(("policy", "added"), [
    ("move-over-0.5", MoveOverGenerator), ("move-over-1-slow-4", MoveOverGenerator),
    ("learned-phantom", OnTwoWayRoads), ("learned-two-way", OnTwoWayRoads),
    ("learned-two-way-stop", OnTwoWayRoads), ("learned-two-way-stop-no-floor", OnTwoWayRoads),
])
def test_each_policy_adds_its_generator_before_the_emergency_generator(policy, added):
    generators = make_policy(policy).generators
    assert isinstance(generators[-1], EmergencyGenerator)
    assert isinstance(generators[-2], added)


def test_move_over_points_carry_their_parameters():
    generators = make_policy("move-over-1-slow-4").generators
    move = next(g for g in generators if isinstance(g, MoveOverGenerator))
    assert (move.settings.offset_m, move.settings.slow_speed_mps) == (1.0, 4.0)
    plain = next(g for g in make_policy("move-over-1.5").generators if isinstance(g, MoveOverGenerator))
    assert (plain.settings.offset_m, plain.settings.slow_speed_mps) == (1.5, None)


def test_the_two_way_policy_moves_the_corridor_and_the_allowance_together():
    generators = make_policy("learned-two-way").generators
    corridor = next(g for g in generators if isinstance(g, FreeOncomingLaneGenerator))
    allowance = next(g for g in generators if isinstance(g, FreeOncomingLaneAllowance))
    assert isinstance(corridor.inner, LearnedHazardGenerator)
    assert isinstance(allowance.inner, OwnLaneAllowanceGenerator)
    assert corridor.settings == allowance.settings
    assert not any(type(g) is LearnedHazardGenerator for g in generators)


@pytest.mark.parametrize(("policy", "walk_credit_mps"),
                         [("learned-two-way", 1.7), ("learned-two-way-stop", 0.0),
                          ("learned-two-way-stop-no-floor", 0.0)])
def test_the_two_way_phantoms_differ_in_walk_credit_only(policy, walk_credit_mps):
    generators = make_policy(policy).generators
    phantom = next(g for g in generators if isinstance(g, OnTwoWayRoads)).inner
    assert phantom.settings.walking_speed_mps == walk_credit_mps
    assert (phantom.settings.decel_mps2, phantom.settings.reaction_time_s) == (5.0, 0.3)
    assert any(isinstance(g, FreeOncomingLaneGenerator) or isinstance(getattr(g, "inner", None),
                                                                       FreeOncomingLaneGenerator)
               for g in generators)


def test_only_the_no_floor_variant_drops_the_learned_speed_floor():
    from constraints.two_way import WithoutSpeedFloorOnTwoWayRoads

    wrapped = [g for g in make_policy("learned-two-way-stop-no-floor").generators
               if isinstance(g, WithoutSpeedFloorOnTwoWayRoads)]
    assert len(wrapped) == 1 and isinstance(wrapped[0].inner, FreeOncomingLaneGenerator)
    # Still the corridor whose centre the planner tracks.
    assert wrapped[0].provides_lateral_reference is True
    assert not any(isinstance(g, WithoutSpeedFloorOnTwoWayRoads)
                   for g in make_policy("learned-two-way-stop").generators)


def test_every_tradeoff_policy_is_registered_and_not_in_the_default_benchmark():
    for name in TRADEOFF_POLICIES:
        assert name in POLICIES
    assert not any(POLICIES[n].in_default_benchmark for n in TRADEOFF_POLICIES if n not in ("lane-keeping",
                                                                                            "learned"))


def test_tuning_layouts_never_appear_in_the_evaluation():
    evaluation = {(e.family, e.variation) for e in benchmark_episodes(500, ["lane-keeping"])}
    tuning = tuning_episodes(200, ["lane-keeping"])
    assert {e.family for e in tuning} == {"random", "parked-row"}
    assert min(e.variation for e in tuning) == TUNING_VARIATION_OFFSET
    assert not evaluation & {(e.family, e.variation) for e in tuning}
    assert not {e.seed for e in benchmark_episodes(500, ["lane-keeping"])} & {e.seed for e in tuning}


@pytest.mark.parametrize(("policy", "group"), [
    ("lane-keeping", "lane keeping, speed scaled"), ("lane-keeping-speed-0.9", "lane keeping, speed scaled"),
    ("move-over-1.5", "move over"), ("move-over-1-slow-4", "move over and slow"), ("rule-g06", "rule"),
    ("learned-two-way", "learned"), ("human", "human"),
])
def test_groups(policy, group):
    assert policy_group(policy) == group


def test_evaluation_policies_are_unique():
    names = evaluation_policies(("rule-g06", "rule-g06"), (6, 8))
    assert len(names) == len(set(names)) and names.count("rule-g06") == 1 and "rule-g08" in names


def point(name: str, t: float, rate: float) -> TradeoffPoint:
    time = PairedTravelTime("lane-keeping", name, 10, 5, 18.0, t, t - 0.1, t + 0.1)
    hits = int(100 * rate)
    return TradeoffPoint(name, policy_group(name), "tta", 100, 100, hits, hits, rate, 0.0, 1.0, 0, rate, 0.0,
                         1.0, 1.0, time)


GROUP = [point("rule-g00", 0.0, 0.30), point("rule-g01", 2.0, 0.10), point("rule-g02", 4.0, 0.0),
         point("rule-g03", 3.0, 0.20)]   # g03 is dominated by g01


def test_the_front_keeps_the_undominated_points_fastest_first():
    assert [p.policy for p in front(GROUP, "collision")] == ["rule-g00", "rule-g01", "rule-g02"]


@pytest.mark.parametrize(("t", "rate", "beyond"), [
    (1.0, 0.10, True),     # the front is at 0.20 at t = 1 s
    (1.0, 0.25, False),
    (2.5, 0.10, False),    # rule-g01 is as fast-or-faster and as safe
    (-1.0, 0.20, True),    # faster than every point and safer than the fastest
    (5.0, 0.01, False),    # slower than rule-g02, which has none
])
def test_beyond_the_front(t, rate, beyond):
    assert beyond_front(point("learned", t, rate), GROUP, "collision") is beyond


def record(policy: str, seed: int, hit: bool, t: float) -> dict[str, object]:
    return {"policy": policy, "family": "random", "variation": seed, "seed": seed,
            "scenario": f"random-{seed}",
            "outcome": "collision" if hit else "goal", "travel_time_s": None if hit else t,
            "collision": "pedestrian" if hit else None, "pedestrian_emerged": True,
            "min_pedestrian_distance_m": 0.0 if hit else 2.0}


def test_the_rule_is_chosen_at_lowest_risk_and_at_the_learned_travel_time():
    records = []
    for seed in range(10):
        records.append(record("learned", seed, seed < 2, 18.0))
        records.append(record("rule-g03", seed, False, 25.0))            # safest, slow
        records.append(record("rule-g06", seed, seed < 1, 18.5))         # within 5 % of learned
        records.append(record("rule-g08", seed, seed < 4, 18.2))         # as fast, riskier
    lowest, matched, table = choose_rule_points(records)
    assert (lowest, matched) == ("rule-g03", "rule-g06")
    assert "lowest risk" in table and "matched time" in table


def test_the_command_refuses_a_folder_that_is_not_its_own(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("a user's file")
    assert main(["bench", "tradeoff", "--out", str(out), "--episodes", "1", "--no-plots"]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "a user's file"


def test_every_point_is_timed_on_the_episodes_all_points_finished():
    records = [record("lane-keeping", 0, False, 10.0), record("learned", 0, False, 11.0),
               record("rule-g06", 0, False, 14.0),
               record("lane-keeping", 1, True, 0.0), record("learned", 1, False, 12.0),
               record("rule-g06", 1, False, 18.0)]
    points = tradeoff_points(records, ["lane-keeping", "learned", "rule-g06", "move-over-1.5"], "tta",
                             n_boot=100)
    assert [p.policy for p in points] == ["lane-keeping", "learned", "rule-g06"]  # move-over never drove
    assert [p.time.pairs for p in points] == [1, 1, 1]
    assert [p.time.difference_s for p in points] == pytest.approx([0.0, 1.0, 4.0])
    assert points[0].collisions == 1 and points[0].goal_rate == 0.5


def test_a_collision_of_any_kind_counts_and_an_early_one_is_not_left_out():
    # Move-over style: the ego hits an oncoming car before the pedestrian walks out. Scored on
    # the pedestrian alone (and over the emerged pedestrians) that episode would vanish.
    oncoming = {**record("move-over-1.5", 0, False, 0.0), "outcome": "collision", "travel_time_s": None,
                "collision": "oncoming", "pedestrian_emerged": False, "min_pedestrian_distance_m": None}
    records = [record("lane-keeping", 0, False, 10.0), oncoming,
               record("lane-keeping", 1, False, 10.0), record("move-over-1.5", 1, True, 0.0)]
    points = {p.policy: p for p in tradeoff_points(records, ["lane-keeping", "move-over-1.5"], "tta",
                                                   n_boot=100)}
    moved = points["move-over-1.5"]
    assert (moved.episodes, moved.emerged) == (2, 1)
    assert (moved.collisions, moved.pedestrian_collisions) == (2, 1)
    assert moved.collision_rate == pytest.approx(1.0) and moved.near_miss_rate == pytest.approx(1.0)
    assert points["lane-keeping"].collisions == 0


def test_the_rule_tuning_counts_a_crash_into_another_road_user():
    records = []
    for seed in range(4):
        records.append(record("learned", seed, False, 18.0))
        # rule-g03 never meets the pedestrian: it leaves the road in half of the episodes.
        crash = {**record("rule-g03", seed, False, 25.0), "outcome": "collision", "travel_time_s": None,
                 "collision": "road_boundary"} if seed < 2 else record("rule-g03", seed, False, 25.0)
        records.append(crash)
        records.append(record("rule-g06", seed, seed < 1, 30.0))
    lowest, _matched, _table = choose_rule_points(records)
    assert lowest == "rule-g06"
