"""The attribution rule does not depend on where the scene is or which way it faces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.collision_attribution import attribute_contact

finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(v0=st.floats(0.0, 20.0), decel=st.floats(0.0, 8.0), other=st.tuples(finite, finite),
       velocity=st.tuples(finite, finite), angle=st.floats(-math.pi, math.pi),
       shift=st.tuples(finite, finite))
def test_the_verdict_is_the_same_in_every_rigidly_moved_frame(v0, decel, other, velocity, angle, shift):
    # An ego braking uniformly (to a stop at most) along +x for 2 s, contact at the end.
    times = 0.1 * np.arange(21)
    speed = np.maximum(v0 - decel * times, 0.0)
    x = np.concatenate([[0.0], np.cumsum(0.1 * 0.5 * (speed[:-1] + speed[1:]))])
    states = np.column_stack([x, np.zeros(21), np.zeros(21), speed, np.zeros(21)])
    base = attribute_contact(1, "car", 2.0, times, states, other, velocity)

    c, s = math.cos(angle), math.sin(angle)
    rotate = np.array([[c, -s], [s, c]])
    moved = states.copy()
    moved[:, :2] = states[:, :2] @ rotate.T + shift
    moved[:, 2] = angle
    turned = attribute_contact(1, "car", 2.0, times, moved, tuple(rotate @ other + shift),
                               tuple(rotate @ velocity))
    assert turned.behind_m == pytest.approx(base.behind_m, abs=1e-6)
    assert turned.closing_mps == pytest.approx(base.closing_mps, abs=1e-6)
    assert turned.ego_deceleration_mps2 == pytest.approx(base.ego_deceleration_mps2, abs=1e-9)
    margins = (abs(base.behind_m), abs(base.closing_mps))
    if min(margins) > 1e-6:  # away from the rule's edges, where rounding may decide
        assert turned.hit_from_behind is base.hit_from_behind
