"""The shared ``Envelope`` type: validation, interpolation, intersection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from constraints import Envelope, EnvelopeFlag
from preempt_base import InvalidInputError


def _env(s, lo, hi, vlo=None, vhi=None, **kw):
    n = len(s)
    return Envelope(s, lo, hi, vlo if vlo is not None else [0.0] * n,
                    vhi if vhi is not None else [20.0] * n, **kw)


def test_interpolates_linearly_and_holds_beyond_the_ends():
    env = _env([0.0, 10.0], [-1.0, 0.0], [1.0, 3.0])
    lo, hi, _, _ = env.at([-5.0, 0.0, 5.0, 10.0, 50.0])
    np.testing.assert_allclose(lo, [-1, -1, -0.5, 0, 0])
    np.testing.assert_allclose(hi, [1, 1, 2, 3, 3])


def test_infinite_bounds_stay_infinite():
    env = _env([0.0, 10.0, 20.0], [-1.0, -np.inf, -1.0], [1.0, 1.0, 1.0])
    lo = env.at([0.0, 5.0, 10.0, 15.0, 20.0])[0]
    assert lo[0] == -1.0 and lo[-1] == -1.0
    assert np.isneginf(lo[1:4]).all()


@pytest.mark.parametrize("row", range(4))
@pytest.mark.parametrize("bound", [np.inf, -np.inf])
def test_finite_says_whether_any_bound_is_infinite(row, bound):
    rows = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], [5.0, 5.0]])
    assert Envelope([0.0, 1.0], *rows).finite
    rows[row, 1] = bound
    env = Envelope([0.0, 1.0], *rows)
    assert not env.finite
    assert not env.intersect(env).finite


@given(st.lists(st.floats(-5, 5), min_size=2, max_size=8), st.lists(st.floats(-5, 5), min_size=2,
                                                                     max_size=8))
def test_intersection_is_pointwise_max_min(a, b):
    sa, sb = np.linspace(0, 30, len(a)), np.linspace(5, 40, len(b))
    ea, eb = _env(sa, a, np.array(a) + 2), _env(sb, b, np.array(b) + 3)
    both = ea.intersect(eb)
    # Between knots the intersection is conservative: never looser than either envelope.
    probe = np.linspace(-5, 45, 401)
    la, ha, _, _ = ea.at(probe)
    lb, hb, _, _ = eb.at(probe)
    lo, hi, _, _ = both.at(probe)
    assert (lo >= np.maximum(la, lb) - 1e-9).all()
    assert (hi <= np.minimum(ha, hb) + 1e-9).all()
    np.testing.assert_allclose(both.at(both.s_m)[0], np.maximum(ea.at(both.s_m)[0], eb.at(both.s_m)[0]),
                               atol=1e-9)
    np.testing.assert_allclose(both.at(both.s_m)[1], np.minimum(ea.at(both.s_m)[1], eb.at(both.s_m)[1]),
                               atol=1e-9)
    assert both.crossed().any() == (both.lateral_lower_m > both.lateral_upper_m).any()


def test_flags_and_validity():
    env = _env([0.0, 1.0], [0.0, 2.0], [1.0, 1.0])
    assert not env.is_valid()
    assert env.crossed().tolist() == [False, True]
    flagged = env.with_flags(EnvelopeFlag.REPAIRED)
    assert EnvelopeFlag.REPAIRED in flagged.flags and not env.flags
    with pytest.raises(ValueError):
        env.s_m[0] = 3.0  # read-only arrays


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"s": [], "lo": [], "hi": []}, r"at least one knot"),
        ({"s": [0.0, 0.0], "lo": [0, 0], "hi": [1, 1]}, r"strictly increasing"),
        ({"s": [0.0, 1.0], "lo": [0.0], "hi": [1, 1]}, r"lateral_lower_m has 1 knots, s_m has 2"),
        ({"s": [0.0, 1.0], "lo": [0.0, np.nan], "hi": [1, 1]}, r"lateral_lower_m contains NaN"),
    ],
)
def test_bad_envelopes_are_rejected(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        _env(kwargs["s"], kwargs["lo"], kwargs["hi"], [0.0] * len(kwargs["s"]),
             [1.0] * len(kwargs["s"]))


def _reference_bound(knots: list[float], values: list[float], x: float) -> float:
    """The documented interpolation rule, one position at a time in plain Python."""
    if x <= knots[0]:
        return values[0]
    if x >= knots[-1]:
        return values[-1]
    i = max(j for j, k in enumerate(knots) if k <= x)
    if x == knots[i]:
        return values[i]
    left, right = values[i], values[i + 1]
    if -np.inf in (left, right):
        return -np.inf
    if np.inf in (left, right):
        return np.inf
    t = (x - knots[i]) / (knots[i + 1] - knots[i])
    return left + t * (right - left)


_BOUND = st.one_of(st.floats(-5, 5), st.sampled_from([np.inf, -np.inf]))


@given(st.lists(st.tuples(st.floats(0.1, 5.0), _BOUND, _BOUND, _BOUND, _BOUND), min_size=1,
                max_size=10),
       st.lists(st.floats(-5.0, 60.0), min_size=1, max_size=12))
def test_bounds_at_matches_a_plain_python_reference(rows, positions):
    """Linear inside, held outside, infinite wherever a segment touches an infinity."""
    knots = np.cumsum([r[0] for r in rows]).tolist()
    columns = [[r[c] for r in rows] for c in range(1, 5)]
    env = Envelope(knots, *columns)
    # Knots themselves are probed too: there a finite knot keeps its own value.
    probe = np.array(positions + knots)
    got = env.bounds_at(probe)
    for c, values in enumerate(columns):
        expected = [_reference_bound(knots, values, float(x)) for x in probe]
        np.testing.assert_allclose(got[c], expected, atol=1e-9)
    # One position at a time (plain floats) and the corridor alone give the same numbers.
    for i, x in enumerate(probe):
        np.testing.assert_array_equal(env.bounds_at(float(x))[:, 0], got[:, i])
    lower, upper = env.lateral_at(probe)
    np.testing.assert_array_equal(np.vstack([lower, upper]), got[:2])


@pytest.mark.parametrize("row", [0, 1, 2, 3])
def test_a_segment_between_opposite_infinities_takes_minus_infinity(row):
    """Inside it the interpolation has no value (NaN); the rule says -inf, on the knots their own."""
    knots = [0.0, 10.0, 20.0, 30.0]
    columns = [[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0], [0.0] * 4, [5.0] * 4]
    columns[row] = [-np.inf, np.inf, 1.0, -np.inf]
    env = Envelope(knots, *columns)
    probe = [-1.0, 0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, np.nan]
    expected = [-np.inf, -np.inf, -np.inf, np.inf, np.inf, 1.0, -np.inf, -np.inf, np.nan]
    np.testing.assert_array_equal(env.bounds_at(probe)[row], expected)
    assert [float(env.bounds_at(x)[row, 0]) for x in probe[:-1]] == expected[:-1]
    if row < 2:
        np.testing.assert_array_equal(env.lateral_at(probe)[row], expected)


@pytest.mark.parametrize("env", [
    Envelope.unbounded(0.0, 10.0),
    _env([0.0, 10.0], [-1.0, 0.0], [1.0, 3.0]),
    _env([0.0, 10.0, 20.0], [-1.0, -np.inf, -1.0], [1.0, 1.0, np.inf]),
], ids=["constant", "finite", "infinite"])
def test_a_nan_position_gives_nan_bounds(env):
    """Not an exception: the low level turns NaN into a rejected QP and a fallback plan."""
    out = env.bounds_at([np.nan, 5.0])
    assert np.isnan(out[:, 0]).all()
    np.testing.assert_array_equal(out[:, 1], env.bounds_at(5.0)[:, 0])
    scalar = env.bounds_at(np.nan)
    assert scalar.shape == (4, 1) and np.isnan(scalar).all()


def test_constant_bounds_are_one_column():
    road = Envelope.constant(0.0, 50.0, -1.75, 5.25, 0.0, np.inf)
    column = road.constant_bounds()
    assert column is not None and column.shape == (4, 1)
    assert column[:, 0].tolist() == [-1.75, 5.25, 0.0, np.inf]
    assert _env([0.0, 10.0], [-1.0, 0.0], [1.0, 3.0]).constant_bounds() is None
    assert Envelope(3.0, -1.0, 1.0, 0.0, 5.0).constant_bounds() is not None


def test_fields_are_read_only_views_of_one_checked_array():
    env = _env([0.0, 1.0], [0.0, 0.5], [1.0, 1.5])
    for name in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(env, name)[0] = 9.0
    # Scalars and lists of different lengths get the field-by-field message, not NumPy's.
    with pytest.raises(InvalidInputError, match="speed_upper_mps has 1 knots, s_m has 2"):
        Envelope([0.0, 1.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], 5.0)
    single = Envelope(3.0, -1.0, 1.0, 0.0, 5.0)
    assert single.n_knots == 1 and single.at(10.0)[1].tolist() == [1.0]


@pytest.mark.parametrize("bounds", [(-1.75, 5.25, 0.0, np.inf), (-np.inf, np.inf, 0.0, 13.9),
                                    (0.5, -0.5, 2.0, 1.0), (1e308, 1.5e308, 1e308, 1.7e308)])
def test_a_constant_envelope_is_the_one_the_full_check_builds(bounds):
    fast = Envelope.constant(10.0, 60.0, *bounds, source="edges")
    full = Envelope([10.0, 60.0], *([value] * 2 for value in bounds), source="edges")
    np.testing.assert_array_equal(fast.stacked_bounds, full.stacked_bounds)
    np.testing.assert_array_equal(fast.s_m, full.s_m)
    assert (fast.source, fast.flags, fast._finite) == (full.source, full.flags, full._finite)
    for name in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps"):
        assert getattr(fast, name).base is fast.stacked_bounds.base
        with pytest.raises(ValueError, match="read-only"):
            getattr(fast, name)[0] = 9.0
    np.testing.assert_array_equal(fast.bounds_at([0.0, 30.0, 99.0]), full.bounds_at([0.0, 30.0, 99.0]))
    assert fast.crossed().tolist() == full.crossed().tolist()
    # Known to be one column from the start, and the column the full check finds.
    assert "_constant_column" in fast.__dict__
    np.testing.assert_array_equal(fast.constant_bounds(), full.constant_bounds())


@pytest.mark.parametrize(("args", "message"), [
    ((5.0, 5.0, -1.0, 1.0), r"strictly increasing"),
    ((6.0, 5.0, -1.0, 1.0), r"strictly increasing"),
    ((np.inf, 5.0, -1.0, 1.0), r"finite and strictly increasing"),
    ((np.nan, 5.0, -1.0, 1.0), r"s_m contains NaN"),
    ((0.0, 5.0, np.nan, 1.0), r"lateral_lower_m contains NaN"),
    ((0.0, 5.0, -1.0, 1.0, 0.0, np.nan), r"speed_upper_mps contains NaN"),
])
def test_a_bad_constant_envelope_gets_the_full_checks_message(args, message):
    with pytest.raises(InvalidInputError, match=message):
        Envelope.constant(*args)


_ROWS_S = np.array([0.0, 2.0, 5.0, 9.0])
_ROWS = np.array([[-1.0, -np.inf, -0.5, -1.0], [1.0, np.inf, 2.0, 1.5], [0.0, 0.0, 1.0, 0.0],
                  [10.0, np.inf, 8.0, 10.0]])


@pytest.mark.parametrize("rows", [_ROWS, np.nan_to_num(_ROWS, posinf=30.0, neginf=-30.0)],
                         ids=["with-infinities", "finite"])
def test_rows_a_generator_computed_make_the_envelope_the_constructor_makes(rows):
    rows = rows.copy()
    fast = Envelope._from_rows(_ROWS_S, rows, "gen", frozenset({"x"}))
    full = Envelope(_ROWS_S, *rows, source="gen", flags={"x"})
    np.testing.assert_array_equal(fast._data, full._data)
    assert (fast.source, fast.flags, fast._finite) == (full.source, full.flags, full._finite)
    assert not fast._data.flags.writeable
    rows[0, 0] = 99.0  # the envelope holds its own copy
    assert fast.lateral_lower_m[0] == full.lateral_lower_m[0]


@pytest.mark.parametrize(("s_m", "rows", "message"), [
    (_ROWS_S, np.where(np.arange(4) == 2, np.nan, _ROWS), r"lateral_lower_m contains NaN at knots \[2\]"),
    (_ROWS_S, np.vstack([_ROWS[:3], [10.0, np.nan, 8.0, 10.0]]), r"speed_upper_mps contains NaN"),
    (np.array([0.0, 2.0, 5.0, np.nan]), _ROWS, r"s_m contains NaN at knots \[3\]"),
    (np.array([0.0, 2.0, 2.0, 9.0]), _ROWS, r"strictly increasing"),
    (np.array([0.0, 5.0, 2.0, 9.0]), _ROWS, r"strictly increasing"),
])
def test_rows_that_fail_a_check_get_the_constructors_message(s_m, rows, message):
    with pytest.raises(InvalidInputError, match=message):
        Envelope._from_rows(s_m, rows, "gen")


def _reference_centre(env: Envelope, x: float, unbounded_m: float) -> float:
    """The corridor's centre at one position, from the plain-Python interpolation rule."""
    knots = env.s_m.tolist()
    lower = _reference_bound(knots, env.lateral_lower_m.tolist(), x)
    upper = _reference_bound(knots, env.lateral_upper_m.tolist(), x)
    if not (np.isfinite(lower) and np.isfinite(upper)):
        return unbounded_m
    return 0.5 * (lower + upper)


@given(st.lists(st.tuples(st.floats(0.1, 5.0), _BOUND, _BOUND), min_size=1, max_size=10),
       st.lists(st.floats(-5.0, 60.0), min_size=1, max_size=12),
       st.sampled_from([np.nan, 0.0, -0.4]))
def test_centre_at_matches_a_plain_python_reference(rows, positions, unbounded_m):
    """The midpoint of the corridor where both sides are finite, the given value elsewhere."""
    knots = np.cumsum([r[0] for r in rows]).tolist()
    env = _env(knots, [r[1] for r in rows], [r[2] for r in rows])
    probe = np.array(positions + knots)
    got = env.centre_at(probe, unbounded_m)
    expected = [_reference_centre(env, float(x), unbounded_m) for x in probe]
    np.testing.assert_allclose(got, expected, atol=1e-9)
    assert got.shape == probe.shape
    # One position at a time gives the same bits as the whole array.
    for i, x in enumerate(probe):
        np.testing.assert_array_equal(env.centre_at(float(x), unbounded_m), got[i:i + 1])


@pytest.mark.parametrize(("lower", "upper", "at_5", "at_15"), [
    ([-1.0, -1.0, -3.0], [1.0, 3.0, 3.0], 0.5, 0.5),              # bounded everywhere
    ([-1.0, -np.inf, -1.0], [1.0, 1.0, 1.0], np.nan, np.nan),     # a side open in the middle
    ([1.0, 1.0, 1.0], [-1.0, -1.0, -1.0], 0.0, 0.0),              # crossed: still the midpoint
])
def test_centre_at_on_hand_computed_corridors(lower, upper, at_5, at_15):
    env = _env([0.0, 10.0, 20.0], lower, upper)
    np.testing.assert_array_equal(env.centre_at([5.0, 15.0]), [at_5, at_15])
    assert env.centre_at(np.array([[0.0, 20.0]])).shape == (2,)
