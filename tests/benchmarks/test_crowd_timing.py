"""The crowd the cycle-time benchmark adds: its size, and nothing in the ego's lane."""

from __future__ import annotations

import pytest

from benchmarks.crowd_timing import CrowdTiming, crowd_around, format_crowd_timing
from scenarios import ROAD_USER_KINDS, study_scenario


@pytest.mark.parametrize("traffic", ["uni", "bi"])
@pytest.mark.parametrize("n", [1, 30, 100])
def test_the_crowd_has_n_users_of_listed_kinds_none_in_the_ego_lane(traffic, n):
    spec = study_scenario(f"van-near-{traffic}")
    crowd = crowd_around(spec, 50.0, n)
    assert len(crowd) == n
    half = 0.5 * spec.road.lane_width_m
    for user in crowd:
        assert user.kind in ROAD_USER_KINDS
        assert user.d_m - 0.5 * user.width_m >= half or user.d_m + 0.5 * user.width_m <= -half
        assert 30.0 <= user.s_m <= 130.0


def test_the_table_states_the_ratio():
    timing = CrowdTiming("learned", 30, 8, 1000, 1.0, 2.0, 1.3, 2.5)
    assert timing.median_ratio == pytest.approx(1.3)
    assert "median ratio 1.30" in format_crowd_timing(timing)
