"""The corridor look-up and the references of one cycle as one CasADi function.

For the knots 1..N of the linearisation trajectory the QP needs the tightest bounds over the
stretch of road the body covers (:func:`planner.mpc.qp.corridor_over_body`, with its rule for
a speed band crossed over the stretch), the lateral
reference clipped into what the body allows and the speed reference clipped into the band
(:meth:`planner.mpc.qp.MpcQp.lateral_reference`). In NumPy that is some forty small array
operations, and in the closed loop, right after OSQP's solve has filled the caches with its
own data, they cost about as much as the rest of the controller outside the solver.
:func:`corridor_function` builds the same computation as one function that
:class:`~planner.mpc.qp.MpcQp` compiles and calls, writing straight into the assembly's input.

The function has a fixed size: envelopes of up to :data:`CORRIDOR_KNOTS` knots, the knots
past the last one set to ``+inf`` (the last segment then has zero slope, so the bounds hold
past the last knot as an envelope holds them, and no stretch contains an infinite knot; the
value after the last knot is read only to be multiplied by 0, so it must be finite). Larger
envelopes take the NumPy look-up.

* The bounds at a stretch's two ends are interpolated on the segment :func:`casadi.low` finds,
  with the envelope's rule for infinite bounds (a position strictly inside a segment with an
  infinite knot, or on that knot, takes that infinity, ``-inf`` first).
* The extreme over the knots strictly inside a stretch comes from a sparse table (the extreme
  over ``2**l`` consecutive knots from every knot, for ``2**l`` up to half
  :data:`STRETCH_KNOTS`): two overlapping look-ups per stretch, whatever the number of knots
  in it up to :data:`STRETCH_KNOTS`. A second output says when a stretch holds more; the
  caller then takes the NumPy look-up.
* A second build leaves the rule for infinities out, for envelopes without an infinite bound
  (``finite=True``). Every aggregate the study's closed loops hand the MPC is finite (the lane
  and the speed limit bound it), and the rule is most of the function's arithmetic: each
  ``if_else`` is two masked terms, their sum and a negation, over the whole horizon.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["CORRIDOR_KNOTS", "STRETCH_KNOTS", "corridor_function"]

CORRIDOR_KNOTS = 160
"""Most envelope knots the function takes, or of the window of them the body's stretches reach.

The learned policy's aggregates have 51-66 knots; the solver benchmark's envelope (0.5 m
apart) puts 129 within the horizon's reach at 12 m/s, one more than the 128 this used to be,
so two cycles in three there took the NumPy look-up (166 us); with 160 the QP update of its
`osqp-piqp` cycle takes 136 against 274 us (median, timers around the call). The table's
depth is set by :data:`STRETCH_KNOTS`, so the call's cost grows only linearly with this
number; in the learned policy's closed loop it took 30-34 us, as at 128 within the noise.
"""
STRETCH_KNOTS = 16
"""Most knots strictly inside one body stretch that the function takes (a power of two).

The body covers 4.7 m of road; the study's aggregates have at most 9 knots in it, the solver
benchmark's envelope (0.5 m apart) 10. A table for every stretch up to 128 knots had seven
levels instead of four, and the call took about 7 us more in the learned policy's closed loop
(median 42 against 35 us).
"""
_LEVELS = STRETCH_KNOTS.bit_length() - 1  # table levels 0..3: blocks of 1 to 8 knots
_LOWER_ROWS = (0, 2)  # lateral lower, speed lower (the rest are upper bounds)


def _upper_speed_slope(knots: ca.MX, values: ca.MX, at: ca.MX, j: ca.MX) -> ca.MX:
    """The slope of the upper speed bound along the road at positions ``at`` [1/s].

    ``j`` is ``at``'s segment (``casadi.low``, as the look-up has it). The segment's slope where
    ``at`` lies inside it (0 past the last knot, whose segment has an infinite end, and where a
    value is infinite).
    """
    k = CORRIDOR_KNOTS
    s0, s1 = knots[j], knots[j + 1]
    v0, v1 = values[3 * k + j], values[3 * k + j + 1]
    inside = ca.logic_and(ca.logic_and(at >= s0, at <= s1), s1 < ca.inf)
    finite = ca.logic_and(ca.fabs(v0) < ca.inf, ca.fabs(v1) < ca.inf)
    return ca.if_else(ca.logic_and(inside, finite), (v1 - v0) / (s1 - s0), 0.0)


def _bounds_at(knots: ca.MX, values: ca.MX, at: ca.MX, finite: bool) -> list[ca.MX]:
    """The four bounds at positions ``at``; ``values`` holds the rows one after the other.

    ``finite`` leaves out the rule for infinite bounds (no value of the envelope is infinite).
    """
    k = CORRIDOR_KNOTS
    j = ca.low(knots, at)  # the segment: last knot at or before, within [0, K - 2]
    s0, s1 = knots[j], knots[j + 1]
    t = ca.fmin(ca.fmax((at - s0) / (s1 - s0), 0.0), 1.0)
    out = []
    for row in range(4):
        v0, v1 = values[row * k + j], values[row * k + j + 1]
        if finite:
            out.append(v0 + t * (v1 - v0))
            continue
        negative = ca.logic_or(ca.logic_and(v0 == -ca.inf, t < 1.0), ca.logic_and(v1 == -ca.inf, t > 0.0))
        positive = ca.logic_or(ca.logic_and(v0 == ca.inf, t < 1.0), ca.logic_and(v1 == ca.inf, t > 0.0))
        both_finite = ca.logic_and(ca.fabs(v0) < ca.inf, ca.fabs(v1) < ca.inf)
        # Selected, never multiplied by a mask: a branch that is not taken must not leak inf * 0.
        inner = ca.if_else(both_finite, v0 + t * (v1 - v0), ca.if_else(t <= 0.0, v0, v1))
        out.append(ca.if_else(negative, -ca.inf, ca.if_else(positive, ca.inf, inner)))
    return out


def _sparse_table(values: ca.MX) -> tuple[ca.MX, list[int]]:
    """Level after level, the largest of ``2**level`` consecutive entries from every entry.

    ``values`` holds the four rows one after the other, the upper bounds negated, so that one
    maximum serves all rows and each level is one operation over all of them. Level ``l``
    drops the last ``2**l - 1`` entries of the one before; an entry whose block runs past its
    row's end mixes in the next row, and the look-up never reads it (its blocks end at a knot
    of the stretch). Returns the levels one after the other and where each starts.
    """
    table, starts, at = [values], [0], 0
    for level in range(1, _LEVELS):
        previous, step = table[-1], 2 ** (level - 1)
        at += previous.numel()
        starts.append(at)
        table.append(ca.fmax(previous[:-step], previous[step:]))
    return ca.vertcat(*table), starts


def corridor_function(n: int, rear_m: float, front_m: float, half_width_m: float,
                      max_speed_mps: float, finite: bool = False, slope: bool = False) -> ca.Function:
    """The look-up for horizon ``n`` as a CasADi function (see the module docstring).

    Input, one vector: the positions ``s`` of knots 1..N (n), the envelope's knots padded to
    :data:`CORRIDOR_KNOTS` with ``+inf``, its four bound rows (one after the other, each
    :data:`CORRIDOR_KNOTS` long, anything past the last knot; finite values with ``finite``),
    the lateral reference wanted at knots 1..N (n), 1 to take the corridor's centre where it is
    bounded instead, and the speed wanted. Outputs: lateral lower, upper, speed lower, upper,
    lateral and speed reference at knots 1..N, one vector (6n); and 1 when some stretch holds
    more than :data:`STRETCH_KNOTS` knots (the first output is then not the corridor), else 0.

    Parameters
    ----------
    n
        Horizon steps N.
    rear_m, front_m
        Body extent behind and ahead of the reference point [m].
    half_width_m
        Half the body width [m] (the lateral reference keeps the body inside).
    max_speed_mps
        Speed limit of the vehicle [m/s].
    finite
        Build for envelopes without infinite bounds: the rule for infinities is left out.
    slope
        A third output: the slopes ``g`` of the speed lower and upper rows along the road at
        knots 1..N (2n; see ``MpcSettings.speed_band_slope``). The upper row's is the slope of
        the bound that is the tightest over the body's stretch (its front or rear end; 0 for a
        knot inside it), where it falls (else 0); the lower row's is the upper row's where the
        band crossed over the stretch and the lower bound was dropped to the upper one, else 0.
    """
    k = CORRIDOR_KNOTS
    packed = ca.MX.sym("corridor_in", n + k + 4 * k + n + 2)
    s, knots = packed[:n], packed[n:n + k]
    values = packed[n + k:n + 5 * k]
    wanted = packed[n + 5 * k:2 * n + 5 * k]
    use_centre, speed_wanted = packed[2 * n + 5 * k], packed[2 * n + 5 * k + 1]
    start, end = s - rear_m, s + front_m
    at_start = _bounds_at(knots, values, start, finite)
    at_end = _bounds_at(knots, values, end, finite)
    # Knots strictly inside (start, end): indices first..last.
    j_start = ca.low(knots, start)
    first = j_start + ca.if_else(knots[j_start] <= start, 1.0, 0.0)
    j_end = ca.low(knots, end)
    last = ca.if_else(knots[j_end + 1] < end, j_end + 1,
                      ca.if_else(knots[j_end] < end, j_end, j_end - 1.0))
    count = last - first + 1.0
    level = ca.MX(0.0)
    for power in range(1, _LEVELS):
        level = level + ca.if_else(count >= 2.0 ** power, 1.0, 0.0)
    # Two look-ups of 2**level knots, from first and ending at last, cover first..last.
    from_first = ca.fmin(ca.fmax(first, 0.0), k - 1.0)
    to_last = ca.fmin(ca.fmax(last - 2.0 ** level + 1.0, 0.0), k - 1.0)
    signed = ca.vertcat(values[:k], -values[k:2 * k], values[2 * k:3 * k], -values[3 * k:])
    table, starts = _sparse_table(signed)
    base = ca.MX(ca.DM(starts))[level]
    bounds, insides = [], []
    for row in range(4):
        at = base + row * k
        inside = ca.if_else(count >= 1.0, ca.fmax(table[at + from_first], table[at + to_last]),
                            -ca.inf)
        insides.append(inside)
        if row in _LOWER_ROWS:
            bounds.append(ca.fmax(ca.fmax(at_start[row], at_end[row]), inside))
        else:
            bounds.append(ca.fmin(ca.fmin(at_start[row], at_end[row]), -inside))
    lo, hi, vlo, vhi = bounds
    crossed = vlo > vhi
    vlo = ca.fmin(vlo, vhi)  # corridor_over_body's rule for a speed band crossed over the body
    # The lateral reference (MpcQp.lateral_reference): the wanted one, or the centre where the
    # corridor is bounded; clipped into the room the half width leaves, that room's centre
    # where there is none.
    low, high = lo + half_width_m, hi - half_width_m
    if finite:
        reference = ca.if_else(use_centre > 0.5, 0.5 * (lo + hi), wanted)
        lateral_ref = ca.if_else(low <= high, ca.fmin(ca.fmax(reference, low), high),
                                 0.5 * (low + high))
    else:
        bounded = ca.logic_and(ca.fabs(lo) < ca.inf, ca.fabs(hi) < ca.inf)
        reference = ca.if_else(ca.logic_and(use_centre > 0.5, bounded), 0.5 * (lo + hi), wanted)
        room_bounded = ca.logic_and(ca.fabs(low) < ca.inf, ca.fabs(high) < ca.inf)
        lateral_ref = ca.if_else(low <= high, ca.fmin(ca.fmax(reference, low), high),
                                 ca.if_else(room_bounded, 0.5 * (low + high), reference))
    speed_ref = ca.fmin(ca.fmax(ca.fmin(ca.fmax(speed_wanted, vlo), vhi), 0.0), max_speed_mps)
    dense = ca.mmax(count) > STRETCH_KNOTS
    outputs = [ca.vertcat(lo, hi, vlo, vhi, lateral_ref, speed_ref), dense]
    if slope:  # the upper speed row's: which of the stretch's ends, or a knot inside, is the bound
        at_start_v, at_end_v, inner_upper = at_start[3], at_end[3], -insides[3]
        at_end_slope = _upper_speed_slope(knots, values, end, j_end)
        at_start_slope = _upper_speed_slope(knots, values, start, j_start)
        g = ca.if_else(at_end_v <= ca.fmin(at_start_v, inner_upper), at_end_slope,
                       ca.if_else(at_start_v <= inner_upper, at_start_slope, 0.0))
        g = ca.fmin(g, 0.0)
        outputs.append(ca.vertcat(ca.if_else(crossed, g, 0.0), g))
    return ca.Function(f"mpc_corridor_{n}", [packed], outputs)
