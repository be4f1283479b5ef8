"""The rules of the road as constraint generators: its edges, the own lane and the speed limit.

* :class:`RoadLimitsGenerator` — the road's edges (hard);
* :class:`OwnLaneAllowanceGenerator` — on a two-way road, the body may reach at most
  ``allowance_m`` past the left edge of its own lane into the opposing lane, except around a
  standing obstacle that leaves too little of the lane free (the static-obstacle generator
  then passes it through the opposing lane when oncoming traffic allows);
* :class:`SpeedLimitGenerator` — the legal speed limit (hard).

With the learned hazard envelopes (:class:`constraints.LearnedHazardGenerator`) they make
:func:`constraints.standard_aggregator`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from constraints._arrays import sorted_unique
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from constraints.obstacles import lane_free_width_m
from preempt_base.validation import require_range

__all__ = ["OwnLaneAllowanceGenerator", "RoadLimitsGenerator", "SpeedLimitGenerator"]


def _constant(context: ConstraintContext, lower: float, upper: float, speed_upper: float,
              source: str) -> Envelope:
    """Bounds that do not change over the context's horizon."""
    return Envelope.constant(context.ego_s_m, context.s_end_m, lower, upper, 0.0, speed_upper, source)


class RoadLimitsGenerator:
    """The body stays between the road's edges, optionally ``margin_m`` inside them (hard).

    Parameters
    ----------
    name
        Label in the aggregate's source.
    margin_m
        How far inside each edge the bound lies [m].
    """

    hard = True

    def __init__(self, name: str = "road-limits", margin_m: float = 0.0) -> None:
        self.name = name
        self.margin_m = require_range("margin_m", margin_m, 0.0, 2.0, low_inclusive=True, unit="m")

    def generate(self, context: ConstraintContext) -> Envelope:
        """Bounds at the road edges (moved inwards by the margin).

        Constant, unless the context's road has a lane-width profile: then the edges' own knots
        over the horizon, exact because both are linear between knots.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        layout = context.layout
        road = context.road
        if road is None or getattr(road, "lane_width_profile", None) is None:
            return _constant(context, layout.right_edge_d_m + self.margin_m,
                             layout.left_edge_d_m - self.margin_m, np.inf, self.name)
        s = _width_knots(context, road)
        bounds = np.empty((4, s.size))
        bounds[0] = road.right_edge_at(s) + self.margin_m
        bounds[1] = road.left_edge_at(s) - self.margin_m
        bounds[2], bounds[3] = 0.0, np.inf
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)


def _width_knots(context: ConstraintContext, road: Any) -> np.ndarray:
    """The ego, the knots of ``road``'s lane-width profile over the horizon, the horizon's end [m]."""
    s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
    return np.concatenate([[context.ego_s_m], road.width_knots(context.ego_s_m, s_end), [s_end]])


@dataclass(frozen=True)
class OwnLaneAllowanceGenerator:
    """On a two-way road, the body may reach at most ``allowance_m`` into the opposing lane."""

    allowance_m: float = 0.5
    """How far past its own lane's left edge the body may go [m]."""
    name: str = "own-lane-allowance"
    """Label in the aggregate's source."""
    hard: bool = False
    """Not hard: a learned swerve may need more room, and the repair then keeps the learned side."""
    clear_width_m: float = 2.3
    """Narrowest free part of the own lane the body needs; where a standing obstacle
    (``context.extras["all_hazards"]``, its flank widened by ``obstacle_margin_m``) leaves less,
    the allowance is lifted, so the body can pass it through the opposing lane [m]."""
    obstacle_margin_m: float = 0.3
    """Clearance added to an obstacle's flank when judging the free part of the lane [m]."""
    release_m: float = 20.0
    """How far before and after such an obstacle the allowance stays lifted [m] (the body swings
    out before it and back after it)."""

    def __post_init__(self) -> None:
        require_range("allowance_m", self.allowance_m, 0.0, 10.0, low_inclusive=True, unit="m")
        require_range("clear_width_m", self.clear_width_m, 0.0, 10.0, low_inclusive=True, unit="m")
        require_range("obstacle_margin_m", self.obstacle_margin_m, 0.0, 5.0, low_inclusive=True, unit="m")
        require_range("release_m", self.release_m, 0.0, 200.0, low_inclusive=True, unit="m")

    def _lifted(self, context: ConstraintContext) -> list[tuple[float, float]]:
        """Stretches where an obstacle leaves less than ``clear_width_m`` of the own lane free."""
        layout = context.layout
        lane_lo, lane_hi = layout.right_edge_d_m, layout.own_lane_left_d_m
        out = []
        for h in context.all_hazards:
            if lane_free_width_m(h, lane_lo, lane_hi, self.obstacle_margin_m) >= self.clear_width_m:
                continue
            out.append((h.s_m - 0.5 * h.length_m - self.release_m, h.s_m + 0.5 * h.length_m + self.release_m))
        return out

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """Upper lateral bound on two-way roads; None on one-way roads.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        layout = context.layout
        if layout.road_type != "bi":
            return None
        upper = layout.own_lane_left_d_m + self.allowance_m
        lifted = [(a, b) for a, b in self._lifted(context) if b > context.ego_s_m and a < context.s_end_m]
        road: Any = context.road
        profiled = road is not None and getattr(road, "lane_width_profile", None) is not None
        width_knots = _width_knots(context, road) if profiled else None
        if not lifted and width_knots is None:
            return _constant(context, -np.inf, upper, np.inf, self.name)
        s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
        edges = [context.ego_s_m, s_end]
        for a, b in lifted:
            edges += [a - 1e-3, a, b, b + 1e-3]
        if width_knots is not None:
            edges += width_knots.tolist()
        s = sorted_unique(np.array([min(max(e, context.ego_s_m), s_end) for e in edges]))
        bound = (np.full(s.size, upper) if width_knots is None
                 else road.own_lane_left_at(s) + self.allowance_m)
        for a, b in lifted:
            bound[(s >= a) & (s <= b)] = np.inf
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1], bounds[2], bounds[3] = -np.inf, bound, 0.0, np.inf
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)


class SpeedLimitGenerator:
    """The legal speed limit (hard); does not apply to an unlimited road.

    Parameters
    ----------
    name
        Label in the aggregate's source.
    """

    hard = True

    def __init__(self, name: str = "speed-limit") -> None:
        self.name = name

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """Upper speed bound at the limit.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        limit = context.layout.speed_limit_mps
        if not np.isfinite(limit):
            return None
        return _constant(context, -np.inf, np.inf, float(limit), self.name)
