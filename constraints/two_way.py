"""Two-way roads: pass a parked vehicle with room from the free oncoming lane, and mind a phantom pedestrian.

On a two-way road the learned corridor moves over only about 0.1 m beside a parked vehicle
(one-way: about 1 m), because the drivers of the study kept to their own lane and the own-lane
allowance caps the body 0.5 m past its lane's left edge. Under the time-to-arrival trigger most
of the learned policy's collisions are there, and in all of them a stop was no longer possible
when the pedestrian became visible. Two remedies, each a generator:

* :class:`FreeOncomingLaneGenerator` shifts the learned corridor a further ``extra_offset_m``
  away from a parked vehicle on the right while the ego passes it, but only when the oncoming
  lane is free over the pass (no oncoming car in that stretch of the oncoming lane before the
  pass ends plus ``time_margin_s`` (8 s: long enough for a stop in the pass), the passing generator's test
  :func:`constraints.passing.oncoming_in_zone`); :class:`FreeOncomingLaneAllowance` lifts the
  own-lane allowance by the same amount over the same stretches, so the two soft bounds do not
  cross.
* :class:`OnTwoWayRoads` applies another generator on two-way roads only: with
  :class:`constraints.OcclusionSpeedLimitGenerator` and a walking speed, it is the speed bound
  from a *phantom pedestrian* at the edge of what is visible (the parked vehicle's front end):
  the car must either stop before the point where that pedestrian could meet it or clear it
  before the pedestrian, walking from the vehicle's flank, reaches the body. A car that moved
  over has further to be reached, so the bound is looser for it.

The shift's zones are those of :mod:`constraints.move_over` (a trapezoid over the pass).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from constraints._arrays import sorted_unique
from constraints._body import require_body_dimensions
from constraints.aggregator import ConstraintGenerator
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from constraints.move_over import PassingZone, passing_zones, zone_weight
from constraints.passing import oncoming_in_zone
from preempt_base.validation import require_range

__all__ = ["FreeOncomingLaneAllowance", "FreeOncomingLaneGenerator", "FreeOncomingLaneSettings",
           "OnTwoWayRoads", "WithoutSpeedFloorOnTwoWayRoads", "free_oncoming_zones"]

_EPS_M = 1e-3
"""Offset of the knots that bound a lifted stretch, so interpolation does not spread it [m]."""


@dataclass(frozen=True)
class FreeOncomingLaneSettings:
    """When and how far the ego uses the free oncoming lane to pass a parked vehicle."""

    extra_offset_m: float = 0.5
    """Further shift of the corridor away from the parked vehicle while passing it [m]."""
    ramp_m: float = 10.0
    """Road length over which the shift builds up before the vehicle and decays after it [m]."""
    margin_m: float = 2.0
    """The full shift holds from the front bumper this far before the vehicle's rear until the
    rear bumper is this far past its front [m]."""
    time_margin_s: float = 8.0
    """An oncoming car must stay out of the passing stretch this long after the pass, timed at the
    current speed, ends [s]. It covers an emergency stop in the pass and the wait for the
    pedestrian to cross: the shifted body then stands in the oncoming lane (measured: with 2 s,
    network episode seed 6 stopped there for 5 s and was hit by the oncoming car)."""
    min_pass_speed_mps: float = 3.0
    """Speed the pass is timed at when the ego is slower [m/s]."""

    def __post_init__(self) -> None:
        require_range("extra_offset_m", self.extra_offset_m, 0.0, 5.0, low_inclusive=True, unit="m")
        require_range("ramp_m", self.ramp_m, 0.0, 100.0, unit="m")
        require_range("margin_m", self.margin_m, 0.0, 50.0, low_inclusive=True, unit="m")
        require_range("time_margin_s", self.time_margin_s, 0.0, 60.0, low_inclusive=True, unit="s")
        require_range("min_pass_speed_mps", self.min_pass_speed_mps, 0.0, 70.0, unit="m/s")


def free_oncoming_zones(context: ConstraintContext, body_front_m: float, rear_overhang_m: float,
                        settings: FreeOncomingLaneSettings) -> list[PassingZone]:
    """Passing zones of the parked vehicles on the right that the ego can pass with the oncoming lane free.

    Parameters
    ----------
    context
        Ego state, road layout, hazards beside the lane and ``extras["oncoming"]``.
    body_front_m, rear_overhang_m
        Rear axle to front bumper / rear axle to rear bumper of the ego [m].
    settings
        The shift's zones and the oncoming-traffic margin.

    Returns
    -------
    list of PassingZone
        Empty on a one-way road; zones the ego has left behind are dropped.
    """
    layout = context.layout
    if layout.road_type != "bi":
        return []
    ego_s = context.ego_s_m
    speed = max(context.ego_speed_mps, settings.min_pass_speed_mps)
    oncoming = context.oncoming
    lane = (layout.own_lane_left_d_m, layout.own_lane_left_d_m + layout.lane_width_m)
    out = []
    for zone in passing_zones(context.hazards, body_front_m, rear_overhang_m, settings.margin_m,
                              settings.ramp_m):
        if zone.sign < 0 or zone.end_m <= ego_s:  # a vehicle on the left is passed inside the own lane
            continue
        stretch = (zone.start_m - rear_overhang_m, zone.end_m + body_front_m)
        until = (zone.end_m - ego_s) / speed + settings.time_margin_s
        if not oncoming_in_zone(oncoming, stretch, lane, until):
            out.append(zone)
    return out


def _lifted(envelope: Envelope, zones: list[PassingZone], rows: tuple[int, ...], extra_m: float,
            ramped: bool) -> Envelope:
    """``envelope`` with ``rows`` (0: lateral lower, 1: lateral upper) raised inside the zones.

    ``ramped`` raises by ``extra_m`` times the zones' trapezoid (the corridor's shift); otherwise
    by ``extra_m`` over each whole zone (room for the shifted corridor, ramps included).
    """
    s0, s1 = float(envelope.s_m[0]), float(envelope.s_m[-1])
    edges = np.array([e for z in zones for e in (z.start_m - _EPS_M, z.start_m, z.hold_start_m, z.hold_end_m,
                                                  z.end_m, z.end_m + _EPS_M)])
    s = sorted_unique(np.concatenate([envelope.s_m, edges[(edges > s0) & (edges < s1)]]))
    bounds = envelope.bounds_at(s)
    raise_by = np.zeros(s.size)
    for z in zones:
        if ramped:
            part = zone_weight(s, z) * extra_m
        else:
            part = np.where((s >= z.start_m) & (s <= z.end_m), extra_m, 0.0)
        np.maximum(raise_by, part, out=raise_by)
    for row in rows:
        bounds[row] = bounds[row] + raise_by  # infinite bounds stay infinite
    return Envelope._from_rows(s, bounds, envelope.source, envelope.flags, knots_checked=True)


class FreeOncomingLaneGenerator:
    """Another generator's corridor, shifted further from a parked vehicle while the oncoming lane is free.

    Parameters
    ----------
    inner
        The generator whose corridor is shifted (the learned hazard envelopes); its name is kept,
        so a planner result finds the envelope under the same name.
    body_front_m, rear_overhang_m, width_m
        The ego body (rear axle to front bumper, to rear bumper; width) [m].
    settings
        The shift and when the oncoming lane counts as free.
    """

    hard = False
    provides_lateral_reference = True
    """The shifted corridor is the path to drive."""

    def __init__(self, inner: ConstraintGenerator, body_front_m: float, rear_overhang_m: float,
                 width_m: float, settings: FreeOncomingLaneSettings | None = None) -> None:
        self.inner = inner
        self.name = inner.name
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else FreeOncomingLaneSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The inner envelope, its corridor shifted left over the free passing zones.

        Parameters
        ----------
        context
            Ego state, road, hazards and oncoming cars.

        Returns
        -------
        Envelope or None
            None when the inner generator does not apply.
        """
        envelope = self.inner.generate(context)
        if envelope is None:
            return None
        zones = free_oncoming_zones(context, self.body_front_m, self.rear_overhang_m, self.settings)
        if not zones:
            return envelope
        return _lifted(envelope, zones, (0, 1), self.settings.extra_offset_m, ramped=True)


class FreeOncomingLaneAllowance:
    """The own-lane allowance, lifted by the shift over the passing zones where the oncoming lane is free.

    Parameters
    ----------
    inner
        The own-lane allowance (:class:`constraints.OwnLaneAllowanceGenerator`).
    body_front_m, rear_overhang_m
        Rear axle to front bumper / to rear bumper of the ego [m].
    settings
        The same settings as the :class:`FreeOncomingLaneGenerator` it makes room for.
    """

    hard = False

    def __init__(self, inner: ConstraintGenerator, body_front_m: float, rear_overhang_m: float,
                 settings: FreeOncomingLaneSettings | None = None) -> None:
        self.inner = inner
        self.name = inner.name
        self.body_front_m = require_range("body_front_m", body_front_m, 0.0, 30.0, unit="m")
        self.rear_overhang_m = require_range("rear_overhang_m", rear_overhang_m, 0.0, 30.0,
                                             low_inclusive=True, unit="m")
        self.settings = settings if settings is not None else FreeOncomingLaneSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The allowance's upper bound, raised by ``extra_offset_m`` over the free passing zones.

        Parameters
        ----------
        context
            Ego state, road, hazards and oncoming cars.

        Returns
        -------
        Envelope or None
            None where the allowance does not apply (one-way roads).
        """
        envelope = self.inner.generate(context)
        if envelope is None:
            return None
        zones = free_oncoming_zones(context, self.body_front_m, self.rear_overhang_m, self.settings)
        if not zones:
            return envelope
        return _lifted(envelope, zones, (1,), self.settings.extra_offset_m, ramped=False)


class _Wrapping:
    """A generator around another: its name (unless given), ``hard`` and ``provides_lateral_reference``.

    Parameters
    ----------
    inner
        The wrapped generator.
    name
        Label in the aggregate's source; the inner generator's name when None.
    """

    def __init__(self, inner: ConstraintGenerator, name: str | None = None) -> None:
        self.inner = inner
        self.name = inner.name if name is None else name
        self.hard = bool(getattr(inner, "hard", False))
        # The planner tracks the centre of the generator that declares it (the learned corridor).
        self.provides_lateral_reference = bool(getattr(inner, "provides_lateral_reference", False))


class OnTwoWayRoads(_Wrapping):
    """Another generator, applied on two-way roads only.

    Parameters
    ----------
    inner
        The generator (e.g. the phantom pedestrian's speed bound, an
        :class:`constraints.OcclusionSpeedLimitGenerator` with a walking speed).
    name
        Label in the aggregate's source; the inner generator's name when None.
    """

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The inner generator's envelope on a two-way road, None on a one-way road.

        Parameters
        ----------
        context
            Ego state and road.

        Returns
        -------
        Envelope or None
            What the inner generator returns, or None.
        """
        if context.layout.road_type != "bi":
            return None
        return self.inner.generate(context)


class WithoutSpeedFloorOnTwoWayRoads(_Wrapping):
    """Another generator with its lowest admissible speed taken to 0 on two-way roads.

    Traced in the trade-off study (``bi-oncoming``, seed 55, time-to-arrival trigger): a stop
    bound without walk credit holds the car to a creep up to the parked vehicle's front edge and
    ends there, and the learned envelope's speed floor just past the vehicle (6-8 m/s, where the
    study's drivers accelerated away) then pulls the plan through the pedestrian's path at
    3 m/s^2; the plain rule, with no floor, was still creeping when the pedestrian appeared, and
    stopped. Without the floor the corridor and the upper speed bound stay, and the car speeds
    up only as its speed reference asks.

    Parameters
    ----------
    inner
        The generator whose floor is dropped (the learned one, or a wrapper of it).
    name
        Label in the aggregate's source; the inner generator's name when None.
    """

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The inner generator's envelope, without its speed floor on a two-way road.

        Parameters
        ----------
        context
            Ego state and road.

        Returns
        -------
        Envelope or None
            What the inner generator returns, its ``speed_lower_mps`` zero on a two-way road.
        """
        envelope = self.inner.generate(context)
        if envelope is None or context.layout.road_type != "bi":
            return envelope
        return dataclasses.replace(envelope, speed_lower_mps=np.zeros(envelope.n_knots))
