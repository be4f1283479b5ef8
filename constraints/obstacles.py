"""Clearance of static obstacles standing on the road: pass through a free gap, or stop.

The learned envelopes shape *how* a careful driver passes a hazard beside the lane; they say
nothing about a parked car standing *in* the lane (third-party scenarios have them: a car
across the lane centre, two cars narrowing both lanes). This generator keeps the body clear of
every perceived hazard (``context.extras["all_hazards"]``) that reaches onto the road:

* hazards whose stretches along the road (extended by the body's length and
  ``longitudinal_margin_m``) overlap form one *conflict zone*;
* in the zone, the free lateral gaps are the road (``road_margin_m`` inside its edges) minus
  each hazard's lateral span widened by ``lateral_margin_m``; the body corridor becomes the
  gap nearest the ego's lane centre that is wide enough for the body;
* when no gap is wide enough, the speed bound falls to zero at a stop line
  ``longitudinal_margin_m`` before the zone, along ``v = sqrt(2 a (s_stop - s))``.

A hazard clear of the road (on the curb) or whose margin-widened span leaves the lane corridor
the body is in untouched, as the study's near hazards do, bounds nothing the body reaches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.validation import require_range
from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints.aggregator import ConstraintContext
from constraints.envelope import Envelope

__all__ = ["StaticObstacleGenerator", "StaticObstacleSettings"]

_UNRESTRICTED = np.array([[np.inf], [0.0], [np.inf]])
"""Lateral upper, speed lower and speed upper bound where no obstacle restricts."""


@dataclass(frozen=True)
class StaticObstacleSettings:
    """Margins of :class:`StaticObstacleGenerator`."""

    lateral_margin_m: float = 0.3
    """Clearance between the body and a hazard's flank [m]."""
    longitudinal_margin_m: float = 1.0
    """Clearance ahead of and behind a hazard, and of the stop line [m]."""
    road_margin_m: float = 0.2
    """Clearance of the road edges in a gap [m]."""
    decel_mps2: float = 4.0
    """Deceleration of the stopping profile [m/s^2]."""

    def __post_init__(self) -> None:
        for name in ("lateral_margin_m", "longitudinal_margin_m", "road_margin_m"):
            require_range(name, getattr(self, name), 0.0, 10.0, low_inclusive=True, unit="m")
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")


class StaticObstacleGenerator:
    """Body corridor through the free gap beside hazards on the road (module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Body width [m].
    settings
        Margins.
    """

    name = "static-obstacles"
    hard = False

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: StaticObstacleSettings | None = None) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else StaticObstacleSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The clearance envelope, or None when no hazard ahead reaches onto the road."""
        st = self.settings
        layout = context.layout
        right, left = layout.right_edge_d_m, layout.left_edge_d_m
        lane_lo, lane_hi = right, layout.own_lane_left_d_m
        ego_front = context.ego_s_m + self.body_front_m
        spans = []
        for h in context.extras.get("all_hazards", context.hazards):
            d_lo, d_hi = h.d_m - 0.5 * h.width_m, h.d_m + 0.5 * h.width_m
            s_lo, s_hi = h.s_m - 0.5 * h.length_m, h.s_m + 0.5 * h.length_m
            if s_hi < context.ego_s_m - self.rear_overhang_m or s_lo > context.s_end_m + self.body_front_m:
                continue
            # Only what stands on the ego's lane (widened by the margin) constrains the body.
            if d_hi + st.lateral_margin_m <= lane_lo + 1e-9 or d_lo - st.lateral_margin_m >= lane_hi - 1e-9:
                continue
            if d_hi <= right or d_lo >= left:
                continue
            zone = (s_lo - self.body_front_m - st.longitudinal_margin_m,
                    s_hi + self.rear_overhang_m + st.longitudinal_margin_m)
            spans.append((zone, (d_lo - st.lateral_margin_m, d_hi + st.lateral_margin_m)))
        if not spans:
            return None
        # Hazards of the ego's lane pull in every other hazard standing beside them.
        for h in context.extras.get("all_hazards", context.hazards):
            d_lo, d_hi = h.d_m - 0.5 * h.width_m, h.d_m + 0.5 * h.width_m
            if d_hi <= right or d_lo >= left:
                continue
            zone = (h.s_m - 0.5 * h.length_m - self.body_front_m - st.longitudinal_margin_m,
                    h.s_m + 0.5 * h.length_m + self.rear_overhang_m + st.longitudinal_margin_m)
            entry = (zone, (d_lo - st.lateral_margin_m, d_hi + st.lateral_margin_m))
            if entry not in spans and any(zone[0] <= z[1] and z[0] <= zone[1] for z, _ in spans):
                spans.append(entry)
        spans.sort()
        groups: list[list[tuple[tuple[float, float], tuple[float, float]]]] = []
        for span in spans:
            if groups and span[0][0] <= max(z[1] for z, _ in groups[-1]):
                groups[-1].append(span)
            else:
                groups.append([span])
        s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
        knots = [context.ego_s_m, s_end]
        for group in groups:
            z0, z1 = min(z[0] for z, _ in group), max(z[1] for z, _ in group)
            knots += [z0 - 1e-3, z0, z1, z1 + 1e-3, z0 - st.longitudinal_margin_m]
        # One sort of the clipped knots and an even spread over the horizon (np.clip's and
        # np.union1d's numbers, in plain floats and one sort).
        clipped = [min(max(knot, context.ego_s_m), s_end) for knot in knots]
        s = sorted_unique(np.concatenate([clipped, even_knots(context.ego_s_m, s_end, 12)]))
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1:] = -np.inf, _UNRESTRICTED
        lower, upper, speed_hi = bounds[0], bounds[1], bounds[3]
        for group in groups:
            z0, z1 = min(z[0] for z, _ in group), max(z[1] for z, _ in group)
            gaps = self._gaps(right + st.road_margin_m, left - st.road_margin_m, [d for _, d in group])
            wide = [g for g in gaps if g[1] - g[0] >= self.width_m]
            inside = (s >= z0) & (s <= z1)
            if wide and ego_front < z1:
                lo, hi = min(wide, key=lambda g: abs(0.5 * (g[0] + g[1])))
                np.maximum(lower, lo, out=lower, where=inside)
                np.minimum(upper, hi, out=upper, where=inside)
            elif not wide:
                stop = z0 - st.longitudinal_margin_m
                np.minimum(speed_hi, np.sqrt(2.0 * st.decel_mps2 * np.maximum(stop - s, 0.0)),
                           out=speed_hi)
        # The knots are clipped into the horizon, so not infinite, and sorted once each; a NaN
        # from a broken perception estimate gets the envelope's own message.
        return Envelope._from_rows(s, bounds, self.name,
                                   knots_checked=not math.isnan(sum(clipped)))

    @staticmethod
    def _gaps(lo: float, hi: float, blocked: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """The free intervals of ``[lo, hi]`` outside every ``blocked`` interval."""
        gaps, cursor = [], lo
        for b_lo, b_hi in sorted(blocked):
            if b_lo > cursor:
                gaps.append((cursor, min(b_lo, hi)))
            cursor = max(cursor, b_hi)
            if cursor >= hi:
                break
        if cursor < hi:
            gaps.append((cursor, hi))
        return [g for g in gaps if g[1] > g[0]]
