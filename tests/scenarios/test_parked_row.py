"""The ``parked-row`` scenario family: rows of 4-12 parked cars with a pedestrian in any gap."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from scenarios import family_names, family_scenario, resolve_scenario
from scenarios.families import PARKED_ROW_CARS, PARKED_ROW_GAPS_M


@pytest.mark.parametrize("variation", range(0, 40, 3))
def test_a_row_has_4_to_12_cars_at_the_right_kerb_with_gaps_in_range(variation):
    spec = family_scenario("parked-row", variation)
    cars = sorted(spec.hazards, key=lambda h: h.s_m)
    assert PARKED_ROW_CARS[0] <= len(cars) <= PARKED_ROW_CARS[1]
    assert all(h.side == "right" and h.kind == "car" for h in cars)
    gaps = np.array([b.rear_s_m - a.front_s_m for a, b in itertools.pairwise(cars)])
    assert (gaps >= PARKED_ROW_GAPS_M[0] - 1e-9).all() and (gaps <= PARKED_ROW_GAPS_M[1] + 1e-9).all()
    assert all(3.4 <= h.length_m <= 6.2 and 1.55 <= h.width_m <= 2.2 for h in cars)
    (pedestrian,) = spec.pedestrians
    assert 0 <= pedestrian.hazard_index < len(spec.hazards)
    assert spec.ego_start_s_m < cars[0].rear_s_m < cars[-1].front_s_m < spec.end_s_m


def test_rows_vary_in_length_road_type_and_the_pedestrian_s_gap():
    specs = [family_scenario("parked-row", v) for v in range(120)]
    counts = {len(s.hazards) for s in specs}
    assert min(counts) == PARKED_ROW_CARS[0] and max(counts) == PARKED_ROW_CARS[1]
    assert {s.road.traffic for s in specs} == {"uni", "bi"}
    # The pedestrian steps out of the first, the last and the gaps between.
    places = {s.pedestrians[0].hazard_index == len(s.hazards) - 1 for s in specs}
    assert places == {True, False}
    assert any(s.pedestrians[0].hazard_index == 0 for s in specs)


def test_the_family_is_registered_and_jittered_episodes_are_reproducible():
    assert "parked-row" in family_names()
    assert resolve_scenario("parked-row:7") == family_scenario("parked-row", 7)
    assert family_scenario("parked-row", 7, seed=3) == family_scenario("parked-row", 7, seed=3)
    assert family_scenario("parked-row", 7, seed=3) != family_scenario("parked-row", 7, seed=4)
