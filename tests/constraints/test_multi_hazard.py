"""The paper's multi-hazard hand-over rule in its three cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import EnvelopeFlag, HandOverRule, hand_over


def test_far_apart_hazards_hand_over_at_the_next_d_thresh():
    handed = hand_over(
        first_s_m=100.0,
        first_length_m=5.2,
        first_active_end_m=15.0,
        next_s_m=160.0,
        next_length_m=9.0,
        next_d_thresh_m=30.0,
    )
    assert handed.rule == HandOverRule.SEPARATE
    assert handed.s_m == pytest.approx(130.0)


def test_boxes_apart_but_behaviours_colliding_use_the_end_of_the_first_box():
    handed = hand_over(
        first_s_m=100.0,
        first_length_m=5.2,
        first_active_end_m=15.0,
        next_s_m=112.0,
        next_length_m=5.2,
        next_d_thresh_m=30.0,
    )
    assert handed.rule == HandOverRule.BOX_END
    assert handed.s_m == pytest.approx(102.6)
    assert handed.box_overlap_fraction == 0.0


def test_overlapping_boxes_use_the_average_of_the_centres():
    handed = hand_over(
        first_s_m=100.0,
        first_length_m=9.0,
        first_active_end_m=15.0,
        next_s_m=106.0,
        next_length_m=5.2,
        next_d_thresh_m=30.0,
    )
    assert handed.rule == HandOverRule.CENTRE_AVERAGE
    assert handed.s_m == pytest.approx(103.0)
    # First box [95.5, 104.5], second [103.4, 108.6]: 1.1 m overlap of the 5.2 m box.
    assert handed.box_overlap_fraction == pytest.approx(1.1 / 5.2)


@settings(max_examples=100, deadline=None)
@given(
    a=st.floats(0, 500),
    gap=st.floats(0, 100),
    la=st.floats(1, 15),
    lb=st.floats(1, 15),
    end=st.floats(0, 40),
    dth=st.floats(0, 60),
)
def test_hand_over_lies_between_the_hazards(a, gap, la, lb, end, dth):
    b = a + gap
    handed = hand_over(a, la, end, b, lb, dth)
    if handed.rule == HandOverRule.SEPARATE:
        assert handed.s_m == pytest.approx(b - dth)
    else:
        assert a <= handed.s_m <= max(b, a + 0.5 * la)
    assert 0.0 <= handed.box_overlap_fraction <= 1.0 + 1e-9


# Rows taken as one long occluder -------------------------------------------------------------

def _car(s, length=4.5, width=1.8, d=-2.5, side="right"):
    from scenarios import Hazard

    return Hazard(s_m=s, d_m=d, length_m=length, width_m=width, side=side)


@pytest.mark.parametrize(("gap", "merged"), [(0.5, True), (3.0, True), (4.0, True), (4.01, False)])
def test_cars_at_most_the_gap_apart_become_one_occluder(gap, merged):
    from constraints.multi_hazard import RowOccluder, merge_rows

    first = _car(100.0)
    second = _car(100.0 + 4.5 + gap)
    out = merge_rows([first, second], 4.0)
    if not merged:
        assert out == (first, second)
        return
    (row,) = out
    assert isinstance(row, RowOccluder) and row.count == 2
    assert row.length_m == pytest.approx(second.front_s_m - first.rear_s_m)
    assert row.s_m == pytest.approx(0.5 * (first.rear_s_m + second.front_s_m))


def test_an_occluder_takes_the_widest_car_and_the_flank_nearest_the_lane():
    from constraints.multi_hazard import merge_rows

    cars = [_car(100.0, width=1.8, d=-2.6), _car(106.0, width=2.2, d=-3.0), _car(112.0, width=1.7, d=-2.4)]
    (row,) = merge_rows(cars, 3.0)
    assert row.width_m == 2.2
    assert row.d_m + 0.5 * row.width_m == pytest.approx(max(c.d_m + 0.5 * c.width_m for c in cars))
    left = [_car(100.0, d=2.6, side="left"), _car(106.0, d=3.0, width=2.2, side="left")]
    (row,) = merge_rows(left, 3.0)
    assert row.d_m - 0.5 * row.width_m == pytest.approx(min(c.d_m - 0.5 * c.width_m for c in left))


def test_a_car_at_the_other_kerb_ends_a_run():
    from constraints.multi_hazard import merge_rows

    cars = [_car(100.0), _car(106.0), _car(108.0, d=2.5, side="left"), _car(112.0)]
    out = merge_rows(cars, 3.0)
    assert [getattr(o, "count", 1) for o in out] == [2, 1, 1]


@pytest.mark.parametrize("y", [-60.0, -10.0, -2.6, -1.0, 0.0, 0.7, 2.6, 5.0, 30.0])
def test_a_drawn_out_behaviour_maps_back_to_the_model(y):
    from constraints import ModelChoice, default_models

    model = default_models()["van-near-uni"]
    choice = ModelChoice(model, True, 1.0, 0.0, stretch_m=20.0)
    offset = float(choice.road_offset_m(y))
    half = 0.5 * model.hazard_length_m
    # Beyond the model's box every key-frame moves out by the stretch; beside it they spread.
    expected = y + 20.0 * np.sign(y) if abs(y) >= half else y * (half + 20.0) / half
    assert offset == pytest.approx(expected)
    assert float(choice.model_y_m(np.array(offset))) == pytest.approx(y)


def test_a_row_taken_as_one_occluder_is_held_along_the_whole_row():
    from constraints import EnvelopeGenerator, GeneratorSettings, default_models
    from scenarios import Hazard, ReferencePath, Road

    road = Road(ReferencePath.straight(400.0), n_lanes=2, traffic="uni")
    cars = [Hazard.parked(road, 100.0 + 6.0 * k, "car", "near", length_m=4.5, width_m=1.8) for k in range(8)]
    merged = EnvelopeGenerator(default_models(), GeneratorSettings(row_merge_gap_m=3.0))
    envelope = merged.generate(80.0, 0.0, 0.0, 10.0, cars, "uni", road=road, horizon_m=80.0)
    beside = (envelope.s_m >= cars[0].rear_s_m) & (envelope.s_m <= cars[-1].front_s_m)
    assert np.isfinite(envelope.lateral_lower_m[beside]).all()
    assert (envelope.lateral_lower_m[beside] >= cars[0].d_m + 0.5 * cars[0].width_m).all()
    assert EnvelopeFlag.OUT_OF_DISTRIBUTION in envelope.flags  # a 46 m occluder: no model that long
