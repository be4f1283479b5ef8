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
* a gap the body cannot use without reaching into the opposing lane of a two-way road is
  not used while an oncoming car (``context.extras["oncoming"]``) would be in the zone before
  the ego has passed it plus ``oncoming_margin_s`` (:func:`constraints.passing.oncoming_in_zone`,
  the ego timed at its speed, at least ``pass_speed_mps``);
* the corridor narrows to the gap linearly over a run-up of ``run_up_m_per_m`` metres per
  metre the body's place in the gap lies off the lane centre, so the body is in the gap,
  straight, when it reaches the zone;
* when no gap is free, the speed bound falls to zero at a stop line ``longitudinal_margin_m``
  before that run-up, along ``v = sqrt(2 a (s_stop - s))``.

The corridor is hard: no soft generator (the learned envelopes, the own-lane allowance) may
narrow it below the body's width, let alone move it onto the obstacle (see
:class:`constraints.ConstraintAggregator`'s ``min_corridor_m``).

A hazard clear of the road (on the curb) or whose margin-widened span leaves the lane corridor
the body is in untouched, as the study's near hazards do, bounds nothing the body reaches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints.context import ConstraintContext, HazardLike
from constraints.envelope import Envelope
from constraints.passing import free_gaps, oncoming_in_zone
from preempt_base.validation import require_range

__all__ = ["StaticObstacleGenerator", "StaticObstacleSettings", "lane_free_width_m"]

_UNRESTRICTED = np.array([[np.inf], [0.0], [np.inf]])
"""Lateral upper, speed lower and speed upper bound where no obstacle restricts."""


def lane_free_width_m(hazard: HazardLike, lane_right_d_m: float, lane_left_d_m: float,
                      margin_m: float) -> float:
    """The widest part of the lane ``[lane_right_d_m, lane_left_d_m]`` left free by a hazard [m].

    The hazard's span is widened by ``margin_m`` on both sides.

    The whole lane when the hazard does not reach into it. A hazard that leaves less than a body
    (and its margins) free stands *in* the lane: the learned envelopes, which describe passing a
    hazard beside the lane, do not apply to it, and the own-lane allowance is lifted around it.
    """
    d_lo = hazard.d_m - 0.5 * hazard.width_m - margin_m
    d_hi = hazard.d_m + 0.5 * hazard.width_m + margin_m
    if d_hi <= lane_right_d_m or d_lo >= lane_left_d_m:
        return lane_left_d_m - lane_right_d_m
    return max(d_lo - lane_right_d_m, lane_left_d_m - d_hi, 0.0)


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
    oncoming_margin_s: float = 2.0
    """An oncoming car must stay out of a gap in its lane this long after the ego has passed [s]."""
    pass_speed_mps: float = 3.0
    """Speed the pass is timed at when the ego is slower [m/s]."""
    run_up_m_per_m: float = 4.0
    """While a gap waits for oncoming traffic, the stop line lies this much further back per
    metre the gap's centre is off the lane centre, so the body can swing out in time [m/m]."""

    def __post_init__(self) -> None:
        for name in ("lateral_margin_m", "longitudinal_margin_m", "road_margin_m"):
            require_range(name, getattr(self, name), 0.0, 10.0, low_inclusive=True, unit="m")
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")
        require_range("oncoming_margin_s", self.oncoming_margin_s, 0.0, 30.0, low_inclusive=True, unit="s")
        require_range("pass_speed_mps", self.pass_speed_mps, 0.0, 30.0, unit="m/s")
        require_range("run_up_m_per_m", self.run_up_m_per_m, 0.0, 50.0, low_inclusive=True, unit="m/m")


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
    hard = True

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: StaticObstacleSettings | None = None) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else StaticObstacleSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The clearance envelope, or None when no hazard ahead reaches onto the road.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        st = self.settings
        layout = context.layout
        right, left = layout.right_edge_d_m, layout.left_edge_d_m
        lane_lo, lane_hi = right, layout.own_lane_left_d_m
        ego_front = context.ego_s_m + self.body_front_m
        spans = []
        for h in context.all_hazards:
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
        for h in context.all_hazards:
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
        oncoming = context.oncoming
        # Per group: its zone, and the gap the body passes through or the stop line before it.
        plans: list[tuple[float, float, tuple[float, float] | None, float, float]] = []
        for group in groups:
            z0, z1 = min(z[0] for z, _ in group), max(z[1] for z, _ in group)
            gaps = free_gaps(right + st.road_margin_m, left - st.road_margin_m, [d for _, d in group])
            passed_s = (z1 - context.ego_s_m) / max(context.ego_speed_mps, st.pass_speed_mps)
            until = passed_s + st.oncoming_margin_s
            wide = [g for g in gaps if g[1] - g[0] >= self.width_m]
            # The body keeps to the gap's side nearest the lane: that strip must be free of
            # oncoming cars when it reaches into their lane.
            free = [g for g in wide
                    if not (layout.road_type == "bi" and self._strip(g)[1] > layout.own_lane_left_d_m
                            and oncoming_in_zone(oncoming, (z0, z1), self._strip(g), until))]
            gap = min(free, key=lambda g: abs(0.5 * (g[0] + g[1]))) if free else None
            # The body swings out into the gap over a run-up before the zone, and waits for
            # oncoming traffic to clear a gap far enough back to swing out into it.
            shift = min((abs(0.5 * sum(self._strip(g))) for g in wide), default=0.0)
            run_up = z0 - st.run_up_m_per_m * shift
            stop = run_up - st.longitudinal_margin_m
            plans.append((z0, z1, gap, stop, run_up))
            knots += [z0 - 1e-3, z0, z1, z1 + 1e-3, stop, run_up]
        # One sort of the clipped knots and an even spread over the horizon (np.clip's and
        # np.union1d's numbers, in plain floats and one sort).
        clipped = [min(max(knot, context.ego_s_m), s_end) for knot in knots]
        s = sorted_unique(np.concatenate([clipped, even_knots(context.ego_s_m, s_end, 12)]))
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1:] = -np.inf, _UNRESTRICTED
        lower, upper, speed_hi = bounds[0], bounds[1], bounds[3]
        road_lo, road_hi = right + st.road_margin_m, left - st.road_margin_m
        for z0, z1, gap, stop, run_up in plans:
            inside = (s >= z0) & (s <= z1)
            if gap is not None and ego_front < z1:
                np.maximum(lower, gap[0], out=lower, where=inside)
                np.minimum(upper, gap[1], out=upper, where=inside)
                ramp = (s >= run_up) & (s < z0)
                if ramp.any() and z0 > run_up:
                    share = (s[ramp] - run_up) / (z0 - run_up)
                    if gap[0] > road_lo:
                        lower[ramp] = np.maximum(lower[ramp], road_lo + (gap[0] - road_lo) * share)
                    if gap[1] < road_hi:
                        upper[ramp] = np.minimum(upper[ramp], road_hi + (gap[1] - road_hi) * share)
            elif gap is None:
                np.minimum(speed_hi, np.sqrt(2.0 * st.decel_mps2 * np.maximum(stop - s, 0.0)),
                           out=speed_hi)
        # The knots are clipped into the horizon, so not infinite, and sorted once each; a NaN
        # from a broken perception estimate gets the envelope's own message.
        return Envelope._from_rows(s, bounds, self.name,
                                   knots_checked=not math.isnan(sum(clipped)))

    def _strip(self, gap: tuple[float, float]) -> tuple[float, float]:
        """The part of a gap the body uses: its width from the gap's side nearest the lane centre."""
        lo, hi = gap
        if abs(lo) <= abs(hi):
            return lo, min(lo + self.width_m + self.settings.lateral_margin_m, hi)
        return max(hi - self.width_m - self.settings.lateral_margin_m, lo), hi
