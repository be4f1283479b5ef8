"""Per-episode jitter of the scenario families: distinct, reproducible, realistic, paired."""

from __future__ import annotations

import pytest

from preempt_base import InvalidInputError
from scenarios import JITTER_RANGES, family_names, family_scenario, jitter_scenario

FAMILIES = ["van-near-uni", "truck-far-bi", "three-hazards", "bi-oncoming", "random", "network"]


def _fingerprint(spec):
    return (spec.road.lane_width_m, spec.road.speed_limit_mps, spec.ego_start_speed_mps,
            tuple((h.s_m, h.d_m) for h in spec.hazards),
            tuple((p.trigger_tta_s, p.walking_speed_mps, p.gap_m) for p in spec.pedestrians))


@pytest.mark.parametrize("family", FAMILIES)
def test_jitter_is_reproducible_from_the_seed(family):
    assert family_scenario(family, 2, seed=11) == family_scenario(family, 2, seed=11)
    assert family_scenario(family, 2, seed=11) != family_scenario(family, 2, seed=12)


def test_no_two_jittered_episodes_are_identical():
    prints = {_fingerprint(family_scenario(f, 0, seed=s)) for f in family_names() for s in range(25)}
    assert len(prints) == 25 * len(family_names())


@pytest.mark.parametrize("family", FAMILIES)
def test_jitter_stays_within_its_ranges(family):
    base = family_scenario(family, 1)
    for seed in range(20):
        spec = family_scenario(family, 1, seed=seed)
        low, high = JITTER_RANGES["lane_width_m"]
        assert low <= spec.road.lane_width_m <= high
        assert abs(spec.road.speed_limit_mps / base.road.speed_limit_mps - 1.0) <= 0.08 + 1e-9
        for h0, h in zip(base.hazards, spec.hazards, strict=True):
            assert abs(h.s_m - h0.s_m) <= 5.5 + 1e-9
            # where it stands relative to its own curb moves by at most 0.15 m
            edge0 = base.road.right_edge_d_m if h0.side == "right" else base.road.left_edge_d_m
            edge = spec.road.right_edge_d_m if h.side == "right" else spec.road.left_edge_d_m
            assert abs((h.d_m - edge) - (h0.d_m - edge0)) <= 0.15 + 1e-9
            assert (h.kind, h.side, h.closeness) == (h0.kind, h0.side, h0.closeness)
        for p in spec.pedestrians:
            assert 1.1 <= p.walking_speed_mps <= 1.7 and 0.25 <= p.aim_fraction <= 0.75
        assert spec.ego_start_speed_mps <= spec.road.speed_limit_mps + 1e-9


def test_emergence_and_trigger_options():
    spec = family_scenario("three-hazards", emergence=1.0, trigger="aimed")
    assert all(p.emergence_probability == 1.0 and p.trigger == "aimed" for p in spec.pedestrians)
    assert family_scenario("three-hazards").pedestrians[0].emergence_probability == 0.3
    with pytest.raises(InvalidInputError, match="emergence_probability must lie in"):
        family_scenario("three-hazards", emergence=1.5)
    with pytest.raises(InvalidInputError, match="trigger must be one of"):
        family_scenario("three-hazards", trigger="late")
    with pytest.raises(InvalidInputError, match="seed must be a non-negative integer"):
        jitter_scenario(family_scenario("three-hazards"), -1)
