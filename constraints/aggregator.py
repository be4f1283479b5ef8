"""Constraint aggregation: every generator that applies, intersected into one safe envelope.

A *constraint generator* is any object with

* ``name: str`` — a label used in the result's ``source``;
* ``generate(context: ConstraintContext) -> Envelope | None`` — the bounds it imposes, or
  ``None`` when it does not apply to this situation;
* optionally ``hard: bool`` (default False) — True for limits that must never be given up
  (road edges, speed limit); a crossed result is repaired inside the hard limits.

:class:`ConstraintAggregator` asks every registered generator, intersects what they return on
the union of their knots (restricted to the context's horizon), and repairs crossed knots:

* lateral: where ``lower > upper`` the corridor becomes ``[upper, lower]`` — the narrowest
  corridor between the two conflicting bounds, the one that gives up least of either — and
  is then clipped into the intersection of the hard generators' bounds;
* speed: where ``lower > upper`` the lower bound drops to the upper one (slower is the safe
  side).

Given ``min_corridor_m`` (a :class:`planner.Planner` gives the body's width and a margin), a
knot whose corridor the soft generators narrowed below it (or crossed) while the hard
generators' corridor there is at least that wide gets the ``min_corridor_m`` window inside the
hard corridor nearest the soft corridor's centre. So a soft preference (a learned swerve, the
own-lane allowance) never squeezes the body onto an obstacle that a hard generator (road edges,
static obstacles, a pass) keeps it clear of: the free gap wins, and the soft generators only
choose where in it the body goes.

Repaired envelopes carry :attr:`EnvelopeFlag.REPAIRED`; crossed bounds never leave the
aggregator. :func:`standard_aggregator` is one with the learned hazard envelopes and the rules
of the road (:mod:`constraints.road_rules`). What a generator reads is in
:mod:`constraints.context`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from constraints._arrays import sorted_unique
from constraints.context import ConstraintContext
from constraints.envelope import Envelope, EnvelopeFlag
from constraints.learned_envelope import EnvelopeGenerator, LearnedHazardGenerator
from constraints.model import ScenarioModelSet, default_models
from constraints.road_rules import OwnLaneAllowanceGenerator, RoadLimitsGenerator, SpeedLimitGenerator
from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["ConstraintAggregator", "ConstraintGenerator", "repair_envelope", "standard_aggregator"]


@runtime_checkable
class ConstraintGenerator(Protocol):
    """A source of bounds (see the module docstring)."""

    @property
    def name(self) -> str:
        """Name of the generator (its key in a planner result); an attribute is enough."""
        ...

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The bounds this generator imposes in ``context``, or None when it does not apply.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        ...


def repair_envelope(envelope: Envelope, hard: Envelope | None = None) -> Envelope:
    """Repair crossed knots (see the module docstring); returns ``envelope`` itself when valid.

    Parameters
    ----------
    envelope
        The envelope to repair.
    hard
        Intersection of the hard generators' bounds the repair stays inside; none when None.
    """
    if envelope.is_valid():
        return envelope
    lo, hi = envelope.lateral_lower_m, envelope.lateral_upper_m
    vlo, vhi = envelope.speed_lower_mps, envelope.speed_upper_mps
    crossed, slow = lo > hi, vlo > vhi
    lateral = bool(crossed.any())
    if lateral:
        lo, hi = lo.copy(), hi.copy()
        lo[crossed], hi[crossed] = envelope.lateral_upper_m[crossed], envelope.lateral_lower_m[crossed]
        if hard is not None:
            hard_lo, hard_hi = hard.lateral_at(envelope.s_m)
            inside = hard_lo <= hard_hi
            # np.clip's own arithmetic, without its Python-level dispatch (a repair is on the
            # per-cycle path whenever a learned swerve meets a road edge).
            lo = np.where(crossed & inside, np.minimum(np.maximum(lo, hard_lo), hard_hi), lo)
            hi = np.where(crossed & inside, np.minimum(np.maximum(hi, hard_lo), hard_hi), hi)
    # Else the corridor is kept as it is (copied into the new array): an emergency stop whose
    # braking band falls below a speed floor crosses only the speed band, every cycle of the stop.
    data = np.empty((5, lo.size))
    data[0], data[1], data[2], data[3], data[4] = envelope.s_m, lo, hi, vlo, vhi
    data[3][slow] = vhi[slow]
    # Checked already: the knots are the envelope's, the bounds its own or clipped into the
    # hard envelope's, neither of which holds NaN; and no longer crossed (the swapped pairs are
    # ordered, and clipping both ends into one interval keeps them so).
    return Envelope._from_checked(data, envelope.source,
                                  envelope.flags | {EnvelopeFlag.REPAIRED}, valid=True)


def _grid(start_m: float, end_m: float, knots: list[np.ndarray]) -> np.ndarray:
    """The union of ``knots`` inside ``[start_m, end_m]`` and its two ends, sorted.

    Usually one envelope (the learned one) has knots from exactly ``start_m`` to ``end_m`` and
    the others (road edges, speed limit) only those two ends: that envelope's knots are then the
    grid, without a sort.
    """
    spanning = None
    for s in knots:
        if s.size == 2 and s[0] == start_m and s[1] == end_m:
            continue
        if spanning is not None or s[0] != start_m or s[-1] != end_m:
            spanning = None
            break
        spanning = s
    else:
        if spanning is not None:
            return spanning
    union = sorted_unique(np.concatenate([[start_m, end_m], *knots]))
    return union[(union >= start_m) & (union <= end_m)]


def _on_grid(envelope: Envelope, grid: np.ndarray) -> np.ndarray:
    """An envelope's four bounds on the aggregator's grid: (4, n), or its (4, 1) column when constant.

    Possibly a read-only view.
    """
    if envelope.s_m is grid or (envelope.s_m.size == grid.size and (envelope.s_m == grid).all()):
        return envelope.stacked_bounds
    column = envelope.constant_bounds()
    if column is not None:
        return column
    return envelope.bounds_at(grid)


def _intersection(bounds: list[np.ndarray], grid: np.ndarray) -> np.ndarray:
    """Pointwise intersection of (4, n) bounds and (4, 1) columns on ``grid`` (n,).

    Returns the (5, n) array of an envelope: the grid, then the four bounds; unbounded (speed
    from 0) without any. The columns (road edges, speed limits, two or three a cycle) are met
    first as plain floats and then once as one column, instead of being spread to the grid one
    by one: the extremes are the same numbers either way.
    """
    data = np.empty((5, grid.size))
    data[0] = grid
    out = data[1:]
    lower = [-np.inf, -np.inf]  # lateral, speed
    upper = [np.inf, np.inf]
    arrays = []
    for b in bounds:
        if b.shape[1] != 1 or out.shape[1] == 1:
            arrays.append(b)
            continue
        lat_lo, lat_hi, v_lo, v_hi = b[:, 0].tolist()
        lower[0], lower[1] = max(lower[0], lat_lo), max(lower[1], v_lo)
        upper[0], upper[1] = min(upper[0], lat_hi), min(upper[1], v_hi)
    column = np.array([[lower[0]], [upper[0]], [lower[1]], [upper[1]]])
    if not arrays:
        out[:] = column
    else:
        # Pairwise extremes into the output (np.stack and a reduction over it give the same
        # numbers, at the cost of a Python-level stack and a copy).
        np.maximum(arrays[0][0::2], column[0::2], out=out[0::2])
        np.minimum(arrays[0][1::2], column[1::2], out=out[1::2])
        for b in arrays[1:]:
            np.maximum(out[0::2], b[0::2], out=out[0::2])
            np.minimum(out[1::2], b[1::2], out=out[1::2])
    np.maximum(out[2], 0.0, out=out[2])
    return data


def _constant_corridor(hard_bounds: list[np.ndarray]) -> tuple[float, float]:
    """The lateral corridor of the hard bounds as two numbers [m]; NaN when one varies.

    What :func:`_intersection` puts at every knot when all of them are (4, 1) columns: the
    largest lower and the smallest upper bound (unbounded without any).
    """
    lower, upper = -math.inf, math.inf
    for b in hard_bounds:
        if b.shape[1] != 1:
            return math.nan, math.nan
        lower, upper = max(lower, float(b[0, 0])), min(upper, float(b[1, 0]))
    return lower, upper


class ConstraintAggregator:
    """Intersect the envelopes of registered generators and repair conflicts.

    Parameters
    ----------
    generators
        Initial generators, asked in order.
    min_corridor_m
        Narrowest corridor the soft generators may leave where the hard ones leave more (the
        module docstring) [m]; 0 keeps every corridor as the intersection and repair make it.
    """

    def __init__(self, generators: Sequence[ConstraintGenerator] = (), min_corridor_m: float = 0.0) -> None:
        self.min_corridor_m = require_range("min_corridor_m", min_corridor_m, 0.0, 10.0, low_inclusive=True,
                                            unit="m")
        self._generators: list[ConstraintGenerator] = []
        for generator in generators:
            self.register(generator)

    @property
    def generators(self) -> tuple[ConstraintGenerator, ...]:
        """Registered generators, in order."""
        return tuple(self._generators)

    def register(self, generator: ConstraintGenerator) -> ConstraintAggregator:
        """Add a generator (returns the aggregator so calls can be chained).

        Parameters
        ----------
        generator
            Any object with ``name`` and ``generate(context)`` (:class:`ConstraintGenerator`).
        """
        if not isinstance(generator, ConstraintGenerator) or not isinstance(generator.name, str):
            raise InvalidInputError(
                f"{generator!r} is not a constraint generator: it needs a `name` string and a "
                "`generate(context)` method")
        if any(g.name == generator.name for g in self._generators):
            raise InvalidInputError(f"a generator named {generator.name!r} is already registered")
        self._generators.append(generator)
        return self

    def unregister(self, name: str) -> None:
        """Remove the generator called ``name``.

        Parameters
        ----------
        name
            A registered generator's name.
        """
        kept = [g for g in self._generators if g.name != name]
        if len(kept) == len(self._generators):
            raise InvalidInputError(f"no generator named {name!r}; registered: "
                                    f"{[g.name for g in self._generators]}")
        self._generators = kept

    def aggregate(self, context: ConstraintContext) -> Envelope:
        """One valid envelope over ``[ego_s_m, s_end_m]`` from every generator that applies.

        Every envelope is evaluated once on one grid, the union of all knots inside the horizon
        plus its two ends, and the bounds are combined there pointwise. This is the exact
        intersection at every knot (pairwise :meth:`Envelope.intersect` would compound
        interpolation between knots) and builds one envelope per cycle instead of one per
        generator.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        start, end = context.ego_s_m, context.s_end_m
        envelopes: list[Envelope] = []
        names: list[str] = []
        hard_mask: list[bool] = []
        for generator in self._generators:
            envelope = generator.generate(context)
            if envelope is None:
                continue
            if not isinstance(envelope, Envelope):
                raise InvalidInputError(
                    f"generator {generator.name!r} returned {type(envelope).__name__}, "
                    "expected Envelope or None")
            envelopes.append(envelope)
            names.append(generator.name)
            hard_mask.append(bool(getattr(generator, "hard", False)))
        grid = _grid(start, end, [e.s_m for e in envelopes])
        flags = frozenset().union(*(e.flags for e in envelopes))
        # Rows: lateral lower, lateral upper, speed lower, speed upper. Every envelope on the grid,
        # then one reduction per side: the unbounded envelope when none applies. An envelope
        # whose knots are the grid (the learned one, usually) is its own values there, and a
        # constant one (road edges, speed limit) its column.
        bounds = [_on_grid(e, grid) for e in envelopes]
        # Checked already: the grid is an envelope's knots or their sorted union inside the
        # horizon, and the bounds are extremes of envelopes' bounds, which hold no NaN.
        data = _intersection(bounds, grid)
        hard_bounds = [b for b, is_hard in zip(bounds, hard_mask, strict=True) if is_hard]
        width = self.min_corridor_m
        hard: np.ndarray | None = None
        if width > 0.0:
            narrow = ~(data[2] - data[1] >= width)
            if narrow.any():
                # The hard corridor: as numbers when every hard envelope is constant (the road
                # edges and the speed limit, in the usual case), which are the values each knot
                # of the spread-out rows would hold, without building and indexing them.
                hard_lo, hard_hi = _constant_corridor(hard_bounds)
                if math.isnan(hard_lo):
                    hard = _intersection(hard_bounds, grid)
                    fits = narrow & (hard[2] - hard[1] >= width)
                elif hard_hi - hard_lo >= width:
                    fits = narrow
                else:
                    fits = None
                if fits is not None and fits.any():
                    # The window nearest the soft corridor's centre (the midpoint of crossed
                    # bounds, the finite side of a half-open corridor) inside the hard corridor.
                    lo, hi = data[1][fits], data[2][fits]
                    centre = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                                      np.where(np.isfinite(lo), lo, hi))
                    if hard is not None:
                        centre = np.minimum(np.maximum(centre, hard[1][fits] + 0.5 * width),
                                            hard[2][fits] - 0.5 * width)
                    else:
                        centre = np.minimum(np.maximum(centre, hard_lo + 0.5 * width),
                                            hard_hi - 0.5 * width)
                    data[1][fits], data[2][fits] = centre - 0.5 * width, centre + 0.5 * width
                    flags = flags | {EnvelopeFlag.REPAIRED}
        result = Envelope._from_checked(data, "+".join(names) or "unbounded", flags)
        if result.is_valid():
            return result
        if not (result.lateral_lower_m > result.lateral_upper_m).any():
            # Only the speed band crossed (an emergency stop's braking band under a speed
            # floor, every cycle of the stop): the repair needs no hard corridor.
            return repair_envelope(result)
        if hard is None:
            hard = _intersection(hard_bounds, grid)
        return repair_envelope(result, Envelope._from_checked(hard, "hard", frozenset()))


def standard_aggregator(models: ScenarioModelSet | None = None, allowance_m: float = 0.5,
                        generator: EnvelopeGenerator | None = None) -> ConstraintAggregator:
    """An aggregator with the learned, road-limit, own-lane-allowance and speed-limit generators.

    Parameters
    ----------
    models
        Scenario models; the shipped :func:`default_models` when omitted.
    allowance_m
        Own-lane allowance on two-way roads [m].
    generator
        A ready envelope generator (overrides ``models``).
    """
    learned = generator or EnvelopeGenerator(models if models is not None else default_models())
    return ConstraintAggregator([LearnedHazardGenerator(learned), RoadLimitsGenerator(),
                                 OwnLaneAllowanceGenerator(allowance_m), SpeedLimitGenerator()])
