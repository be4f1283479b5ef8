"""Two NumPy functions the generators call every cycle, without their Python-level dispatch.

``np.linspace`` and ``np.unique`` are Python functions around a few array calls; on the
arrays of an envelope (tens of knots) their own argument handling is most of their cost
(measured: 7.6 against 2.3 us for 51 knots, 9.1 against 4.6 us for 70 values). These give the
same numbers: the same arithmetic, in the same order.
"""

from __future__ import annotations

import numpy as np

_STEPS: dict[int, np.ndarray] = {}
"""0, 1, ..., count - 1 as floats, by count (read-only; a handful of counts occur)."""


def even_knots(start: float, stop: float, count: int) -> np.ndarray:
    """``np.linspace(start, stop, count)`` for ``count >= 2``: the same floats.

    NumPy's own rule: ``arange(count) * step + start`` with ``step = (stop - start) /
    (count - 1)``, and the last one set to ``stop``.
    """
    steps = _STEPS.get(count)
    if steps is None:
        steps = np.arange(count, dtype=float)
        steps.setflags(write=False)
        _STEPS[count] = steps
    knots = steps * ((stop - start) / (count - 1))
    knots += start
    knots[-1] = stop
    return knots


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique`` of a 1-D float array without NaN: sorted, each value once.

    (NaN values are not merged into one, as ``np.unique`` does; the envelope's checks reject
    them either way.)
    """
    ordered = np.sort(values)
    if ordered.size < 2:
        return ordered
    keep = np.empty(ordered.size, dtype=bool)
    keep[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=keep[1:])
    return ordered[keep]
