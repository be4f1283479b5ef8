"""The paper's multi-hazard hand-over rule in its three cases."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import HandOverRule, hand_over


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
