"""Passing a stopped car or a slow cyclist with lateral clearance, where the road and oncoming traffic allow.

A road user in the ego's corridor ahead (:func:`in_corridor`) that stands or is slow
(``vs <= slow_fraction`` of the speed limit) is passed when :func:`pass_gap` finds a lateral gap
for the body beside it over the whole pass:

* the pass takes ``T = (gap to its rear + its length + the body's length + 2 margins) /
  (v - vs)`` at the ego's speed ``v`` (at least ``min_pass_speed_mps``), and over it the road
  user moves on by ``vs T``: the *pass zone* runs from its rear now (less the body's front and
  ``longitudinal_margin_m``) to its front at the end of the pass (plus the rear overhang and the
  margin), in rear-axle positions;
* the free gaps are the road (``road_margin_m`` inside its edges) minus the road user's span
  widened by its clearance (``vulnerable_clearance_m`` for pedestrians and cyclists: 1.5 m, what
  German traffic law (StVO section 5(4)) asks when passing them in town; ``clearance_m`` for
  others) and minus every parked hazard, obstacle and other road user in the zone;
* a gap the body cannot use without reaching into the opposing lane is refused while an
  oncoming car (``context.extras["oncoming"]``) would be in the zone before the pass ends plus
  ``time_margin_s`` (:func:`oncoming_in_zone`).

The :class:`PassingGenerator` turns the gap into a hard corridor over the pass zone. When there
is no such gap, it does not apply, and the :class:`constraints.FollowingGenerator` follows the
road user instead (it asks :func:`pass_gap` the same question).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints.context import ConstraintContext, HazardLike, OncomingLike
from constraints.envelope import Envelope
from constraints.road_users import RoadUserTrack
from preempt_base.validation import require_range

__all__ = ["PassingGenerator", "PassingSettings", "free_gaps", "in_corridor", "oncoming_in_zone", "pass_gap"]


@dataclass(frozen=True)
class PassingSettings:
    """When and with what clearance :class:`PassingGenerator` passes."""

    slow_fraction: float = 0.6
    """A road user slower than this fraction of the speed limit may be passed."""
    clearance_m: float = 0.5
    """Lateral clearance between the body and a vehicle it passes [m]."""
    vulnerable_clearance_m: float = 1.5
    """Lateral clearance between the body and a cyclist or pedestrian it passes [m]."""
    longitudinal_margin_m: float = 1.5
    """Clearance ahead of and behind the road user over the pass [m]."""
    road_margin_m: float = 0.2
    """Clearance of the road edges in the gap [m]."""
    min_pass_speed_mps: float = 3.0
    """Speed the pass is timed at when the ego is slower (starting from a stop) [m/s]."""
    time_margin_s: float = 2.0
    """An oncoming car must stay out of the pass zone this long after the pass ends [s]."""
    corridor_margin_m: float = 0.3
    """How far beside the body's strip a road user's flank still counts as in the corridor [m]."""

    def __post_init__(self) -> None:
        require_range("slow_fraction", self.slow_fraction, 0.0, 1.0, low_inclusive=True)
        for name in ("clearance_m", "vulnerable_clearance_m", "longitudinal_margin_m", "road_margin_m",
                     "corridor_margin_m"):
            require_range(name, getattr(self, name), 0.0, 10.0, low_inclusive=True, unit="m")
        require_range("min_pass_speed_mps", self.min_pass_speed_mps, 0.0, 30.0, unit="m/s")
        require_range("time_margin_s", self.time_margin_s, 0.0, 30.0, low_inclusive=True, unit="s")


def in_corridor(track: RoadUserTrack, context: ConstraintContext, body_width_m: float,
                margin_m: float) -> bool:
    """True when the road user's lateral span overlaps the strip the ego's body sweeps.

    The strip runs from the lane centre to where the ego is now (a body passing a parked car is
    still in its lane's business), widened by half the body's width and ``margin_m``.
    """
    half = 0.5 * body_width_m + margin_m
    lo, hi = min(context.ego_d_m, 0.0) - half, max(context.ego_d_m, 0.0) + half
    return track.d_m + 0.5 * track.width_m > lo and track.d_m - 0.5 * track.width_m < hi


def free_gaps(lo: float, hi: float, blocked: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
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


def oncoming_in_zone(oncoming: Iterable[OncomingLike], zone: tuple[float, float],
                     lateral: tuple[float, float],
                     until_s: float) -> bool:
    """True when an oncoming car overlaps the stretch ``zone`` and the strip ``lateral`` before ``until_s``.

    Each car (``s_m``, ``d_m``, ``vs_mps``, ``length_m``, ``width_m``) at constant velocity.
    """
    z0, z1 = zone
    for car in oncoming:
        half_w = 0.5 * float(car.width_m)
        if float(car.d_m) + half_w <= lateral[0] or float(car.d_m) - half_w >= lateral[1]:
            continue
        near, far = float(car.s_m) - 0.5 * float(car.length_m), float(car.s_m) + 0.5 * float(car.length_m)
        vs = float(getattr(car, "vs_mps", 0.0) or 0.0)
        if abs(vs) < 0.1:
            if near < z1 and far > z0:
                return True
            continue
        # The car's stretch [near + vs t, far + vs t] overlaps [z0, z1] for t between t_a and t_b.
        t_a, t_b = sorted(((z1 - near) / vs, (z0 - far) / vs))
        if t_a < until_s and t_b > 0.0:
            return True
    return False


_NOT_PASSED = frozenset({"pedestrian"})
"""Kinds never passed: a person in the ego's path is the emergency generator's (stop, or swerve
only when stopping is impossible)."""


def _clearance(track: RoadUserTrack, settings: PassingSettings) -> float:
    return settings.vulnerable_clearance_m if track.kind.is_vulnerable else settings.clearance_m


def pass_gap(context: ConstraintContext, track: RoadUserTrack, body_front_m: float,
             rear_overhang_m: float, width_m: float, settings: PassingSettings
             ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The pass zone (rear-axle positions) and the body's lateral gap, or None.

    None when the road user is not passed (see the module docstring).

    Parameters
    ----------
    context
        The ego, the road's layout, the hazards and ``extras`` of this cycle.
    track
        The road user that may be passed.
    body_front_m
        Rear axle to front bumper of the ego [m].
    rear_overhang_m
        Rear axle to rear bumper of the ego [m].
    width_m
        Width of the ego [m].
    settings
        The passing rule's parameters.
    """
    if track.name in _NOT_PASSED:
        return None
    limit = context.layout.speed_limit_mps
    reference = float(limit) if math.isfinite(limit) else max(context.ego_speed_mps, 1.0)
    if track.vs_mps < -0.2 or track.vs_mps > settings.slow_fraction * reference:
        return None
    speed = max(context.ego_speed_mps, settings.min_pass_speed_mps)
    closing = speed - max(track.vs_mps, 0.0)
    if closing <= 0.5:
        return None
    rear, front = track.s_m - 0.5 * track.length_m, track.s_m + 0.5 * track.length_m
    body_length = body_front_m + rear_overhang_m
    to_rear = max(rear - (context.ego_s_m + body_front_m), 0.0)
    duration = (to_rear + track.length_m + body_length + 2.0 * settings.longitudinal_margin_m) / closing
    zone = (rear - body_front_m - settings.longitudinal_margin_m,
            front + max(track.vs_mps, 0.0) * duration + rear_overhang_m + settings.longitudinal_margin_m)
    clearance = _clearance(track, settings)
    blocked = [(track.d_m - 0.5 * track.width_m - clearance, track.d_m + 0.5 * track.width_m + clearance)]
    others: tuple[HazardLike | RoadUserTrack, ...] = (*context.all_hazards, *context.road_users)
    for other in others:
        if other is track:
            continue
        o_lo, o_hi = other.s_m - 0.5 * other.length_m, other.s_m + 0.5 * other.length_m
        if o_hi + rear_overhang_m >= zone[0] and o_lo - body_front_m <= zone[1]:
            blocked.append((other.d_m - 0.5 * other.width_m - settings.clearance_m,
                            other.d_m + 0.5 * other.width_m + settings.clearance_m))
    layout = context.layout
    gaps = free_gaps(layout.right_edge_d_m + settings.road_margin_m,
                     layout.left_edge_d_m - settings.road_margin_m, blocked)
    until = duration + settings.time_margin_s
    oncoming = context.oncoming
    for lo, hi in sorted((g for g in gaps if g[1] - g[0] >= width_m), key=lambda g: abs(0.5 * (g[0] + g[1]))):
        needs_opposing = layout.road_type == "bi" and lo + width_m > layout.own_lane_left_d_m
        if needs_opposing and oncoming_in_zone(oncoming, zone, (lo, hi), until):
            continue
        return zone, (lo, hi)
    return None


class PassingGenerator:
    """A hard corridor beside a stopped or slow road user in the ego's corridor (module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Body width [m].
    settings
        Clearances and when to pass.
    """

    name = "passing"
    hard = True

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: PassingSettings | None = None) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else PassingSettings()

    def passes(self, context: ConstraintContext) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The (zone, gap) of every road user passed in ``context``.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        front = context.ego_s_m + self.body_front_m
        out = []
        for track in context.road_users:
            if track.s_m + 0.5 * track.length_m < context.ego_s_m - self.rear_overhang_m:
                continue  # behind the ego
            if track.s_m - 0.5 * track.length_m > context.s_end_m + front - context.ego_s_m:
                continue  # beyond the horizon
            if not in_corridor(track, context, self.width_m, self.settings.corridor_margin_m):
                continue
            found = pass_gap(context, track, self.body_front_m, self.rear_overhang_m, self.width_m,
                             self.settings)
            if found is not None:
                out.append(found)
        return out

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The corridor through each pass's gap over its zone, or None when nothing is passed.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        passes = self.passes(context)
        if not passes:
            return None
        s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
        knots = [context.ego_s_m, s_end]
        for (z0, z1), _gap in passes:
            knots += [z0 - 1e-3, z0, z1, z1 + 1e-3]
        clipped = [min(max(knot, context.ego_s_m), s_end) for knot in knots]
        s = sorted_unique(np.concatenate([clipped, even_knots(context.ego_s_m, s_end, 8)]))
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1], bounds[2], bounds[3] = -np.inf, np.inf, 0.0, np.inf
        for (z0, z1), (lo, hi) in passes:
            inside = (s >= z0) & (s <= z1)
            np.maximum(bounds[0], lo, out=bounds[0], where=inside)
            np.minimum(bounds[1], hi, out=bounds[1], where=inside)
        return Envelope._from_rows(s, bounds, self.name, knots_checked=not math.isnan(sum(clipped)))
