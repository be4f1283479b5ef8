from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from constraints._arrays import even_knots, sorted_unique

position = st.floats(-1e6, 1e6, allow_nan=False)


@given(start=position, length=st.floats(0.0, 1e3), count=st.integers(2, 300))
def test_even_knots_are_numpys_linspace(start, length, count):
    np.testing.assert_array_equal(even_knots(start, start + length, count),
                                  np.linspace(start, start + length, count))


@given(values=st.lists(st.one_of(position, st.sampled_from([0.0, 1.5, -2.0, np.inf, -np.inf])),
                       max_size=80))
def test_sorted_unique_is_numpys_unique(values):
    array = np.array(values, dtype=float)
    np.testing.assert_array_equal(sorted_unique(array), np.unique(array))


def test_even_knots_are_a_new_array_each_call():
    first = even_knots(0.0, 1.0, 5)
    first[0] = 9.0
    assert even_knots(0.0, 1.0, 5)[0] == 0.0
