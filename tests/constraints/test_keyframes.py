"""Key-frame extraction: known piecewise cubics, tolerance invariant, input validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from constraints import KeyframeSettings, extract_keyframes
from preempt_base import InvalidInputError

TIGHT = KeyframeSettings(lateral_tolerance_m=1e-6, speed_tolerance_mps=1e-6)


@pytest.mark.parametrize(
    ("knots", "lateral", "speed"),
    [
        ([0, 30, 60, 100], [0.0, 0.8, 1.6, 1.2], [10.0, 8.0, 6.5, 9.0]),
        ([0, 45, 100], [0.0, 1.5, 0.0], [10.0, 10.0, 10.0]),
        ([0, 12, 40, 41, 77, 100], [0.0, 0.1, 1.0, 1.1, 0.4, 0.0], [9.0, 8.5, 7.0, 7.0, 8.0, 9.0]),
    ],
)
def test_recovers_the_knots_of_a_natural_cubic_spline(knots, lateral, speed):
    y = np.arange(0.0, 101.0)
    values = np.column_stack(
        [
            CubicSpline(y[knots], lateral, bc_type="natural")(y),
            CubicSpline(y[knots], speed, bc_type="natural")(y),
        ]
    )
    assert extract_keyframes(y, values, TIGHT).tolist() == knots


def test_straight_line_needs_only_its_end_points():
    y = np.linspace(-50.0, 30.0, 200)
    values = np.column_stack([0.02 * y, 10.0 - 0.01 * y])
    assert extract_keyframes(y, values, TIGHT).tolist() == [0, 199]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), lateral_tol=st.floats(0.01, 0.3), speed_tol=st.floats(0.05, 0.5))
def test_spline_through_keyframes_stays_within_tolerance(seed, lateral_tol, speed_tol):
    rng = np.random.default_rng(seed)
    y = np.cumsum(rng.uniform(0.3, 1.5, size=120))
    values = np.column_stack(
        [np.cumsum(rng.normal(0, 0.05, y.size)), 10 + np.cumsum(rng.normal(0, 0.1, y.size))]
    )
    chosen = KeyframeSettings(
        lateral_tolerance_m=lateral_tol, speed_tolerance_mps=speed_tol, max_keyframes=200
    )
    knots = extract_keyframes(y, values, chosen)
    assert knots[0] == 0 and knots[-1] == y.size - 1
    assert (np.diff(knots) > 0).all()
    fit = CubicSpline(y[knots], values[knots], axis=0, bc_type="natural")(y)
    assert np.all(np.abs(fit[:, 0] - values[:, 0]) <= lateral_tol * (1 + 1e-9))
    assert np.all(np.abs(fit[:, 1] - values[:, 1]) <= speed_tol * (1 + 1e-9))


def test_rejects_positions_that_do_not_increase():
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        extract_keyframes(np.array([0.0, 1.0, 1.0, 2.0]), np.zeros((4, 2)))


def test_rejects_wrong_value_shape():
    with pytest.raises(InvalidInputError, match=r"shape \(N, 2\)"):
        extract_keyframes(np.arange(5.0), np.zeros((5, 3)))


def test_rejects_bad_tolerance():
    with pytest.raises(InvalidInputError, match="lateral_tolerance_m"):
        KeyframeSettings(lateral_tolerance_m=0.0)
