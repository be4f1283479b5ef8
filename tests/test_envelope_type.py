"""The shared ``Envelope`` type: validation, interpolation, intersection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common import InvalidInputError
from constraints import Envelope, EnvelopeFlag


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
