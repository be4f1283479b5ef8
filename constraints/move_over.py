"""The baselines one would build first: move over while passing a parked vehicle, and slow down.

*Move over* is lane keeping with its path shifted by a fixed ``X`` away from every parked
vehicle beside the ego lane while the car passes it: the shift builds up linearly over
``ramp_m`` of road before the front bumper reaches the hazard's rear (less ``margin_m``), is
held until the rear bumper is ``margin_m`` past the hazard's front, and decays over
``ramp_m`` after it. The corridor is the body at that offset plus ``band_m`` on each side, so
its centre, which the planner tracks (``provides_lateral_reference``), is the shifted path.

*Move over and slow down* adds a fixed speed bound ``slow_speed_mps`` while the front bumper
is within ``slow_before_m`` before the hazard's front end and ``slow_after_m`` past it, where a
hidden pedestrian steps out. Neither knows how people drive past hazards: ``X`` and the speed
are fixed numbers, the points of a sweep (``benchmarks.policies``, ``preempt bench
tradeoff``).

Several hazards: each side's shift is the largest of its hazards' (a row is passed at ``X``
throughout, not at ``X`` per car), and a hazard on the left shifts the path to the right.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints._hazard_geometry import hazard_side_sign
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["MoveOverGenerator", "MoveOverSettings", "PassingZone", "passing_zones", "zone_weight"]

_EPS_M = 1e-3
"""Offset of the knots that switch a bound between finite and infinite [m]: interpolation
never spreads a bound beyond its zone by more than this."""


@dataclass(frozen=True)
class PassingZone:
    """Where the ego passes one hazard, in rear-axle positions along the road [m]."""

    start_m: float
    """The shift starts building up here."""
    hold_start_m: float
    """The full shift is reached here (the front bumper ``margin_m`` before the hazard's rear)."""
    hold_end_m: float
    """The full shift is held up to here (the rear bumper ``margin_m`` past the hazard's front)."""
    end_m: float
    """The shift has decayed to zero here."""
    sign: float
    """+1 for a hazard on the right (the path moves left), -1 for one on the left."""
    hazard_front_m: float
    """Road position of the hazard's front end, where a hidden pedestrian steps out."""

    def __post_init__(self) -> None:
        if not self.start_m <= self.hold_start_m <= self.hold_end_m <= self.end_m:
            raise InvalidInputError(f"a passing zone needs start <= hold start <= hold end <= end, got "
                                    f"{self.start_m}, {self.hold_start_m}, {self.hold_end_m}, {self.end_m}")
        if self.sign not in (-1.0, 1.0):
            raise InvalidInputError(f"sign must be +1 or -1, got {self.sign!r}")


def passing_zones(hazards: Sequence[Any], body_front_m: float, rear_overhang_m: float,
                  margin_m: float, ramp_m: float) -> list[PassingZone]:
    """The passing zone of every hazard (see the module docstring).

    Parameters
    ----------
    hazards
        Hazards beside the ego lane (``s_m``, ``length_m``, ``side``).
    body_front_m, rear_overhang_m
        Rear axle to front bumper / rear axle to rear bumper of the ego [m].
    margin_m
        Longitudinal clearance of the full shift ahead of and behind the hazard [m].
    ramp_m
        Road length over which the shift builds up and decays [m].

    Returns
    -------
    list of PassingZone
        One per hazard, in the order given.
    """
    zones = []
    for h in hazards:
        rear, front = float(h.s_m) - 0.5 * float(h.length_m), float(h.s_m) + 0.5 * float(h.length_m)
        hold_start = rear - body_front_m - margin_m
        hold_end = front + rear_overhang_m + margin_m
        zones.append(PassingZone(hold_start - ramp_m, hold_start, hold_end, hold_end + ramp_m,
                                 hazard_side_sign(h), front))
    return zones


def zone_weight(s_m: np.ndarray, zone: PassingZone) -> np.ndarray:
    """How much of the full shift applies at rear-axle positions ``s_m``: 0-1, a trapezoid.

    Parameters
    ----------
    s_m
        Rear-axle positions along the road [m].
    zone
        The passing zone.

    Returns
    -------
    numpy.ndarray
        0 outside the zone, 1 over its hold, linear over the ramps.
    """
    knots = [zone.start_m, zone.hold_start_m, zone.hold_end_m, zone.end_m]
    return np.interp(s_m, knots, [0.0, 1.0, 1.0, 0.0])


@dataclass(frozen=True)
class MoveOverSettings:
    """Parameters of the move-over baseline (see the module docstring)."""

    offset_m: float = 1.0
    """``X``: how far the lane-keeping path moves away from the hazard while passing it [m]."""
    ramp_m: float = 10.0
    """Road length over which the shift builds up before the hazard and decays after it [m]."""
    margin_m: float = 2.0
    """The full shift holds from the front bumper this far before the hazard's rear until the
    rear bumper is this far past its front [m]."""
    band_m: float = 0.1
    """Room on each side of the body in the corridor [m]; the aggregator widens a corridor
    narrower than its minimum around the same centre."""
    knot_spacing_m: float = 1.0
    """Spacing of the corridor's knots along the road (a row's overlapping ramps bend between
    the zones' own breakpoints) [m]."""
    slow_speed_mps: float | None = None
    """Speed bound near the hazard's front (move over *and slow down*); None: no speed bound [m/s]."""
    slow_before_m: float = 10.0
    """The speed bound holds from the front bumper this far before the hazard's front end [m]."""
    slow_after_m: float = 1.0
    """... until the front bumper is this far past it (where a hidden pedestrian steps out) [m]."""

    def __post_init__(self) -> None:
        require_range("offset_m", self.offset_m, 0.0, 5.0, low_inclusive=True, unit="m")
        require_range("ramp_m", self.ramp_m, 0.0, 100.0, unit="m")
        require_range("margin_m", self.margin_m, 0.0, 50.0, low_inclusive=True, unit="m")
        require_range("band_m", self.band_m, 0.0, 2.0, low_inclusive=True, unit="m")
        require_range("knot_spacing_m", self.knot_spacing_m, 0.0, 50.0, unit="m")
        if self.slow_speed_mps is not None:
            require_range("slow_speed_mps", self.slow_speed_mps, 0.0, 70.0, unit="m/s")
        require_range("slow_before_m", self.slow_before_m, 0.0, 200.0, low_inclusive=True, unit="m")
        require_range("slow_after_m", self.slow_after_m, 0.0, 50.0, low_inclusive=True, unit="m")


class MoveOverGenerator:
    """Lane keeping shifted away from every hazard beside the lane, optionally slowed (soft).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper of the ego [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Body width [m].
    settings
        The shift and the speed bound.
    name
        Label in the aggregate's source.
    """

    hard = False
    provides_lateral_reference = True
    """The shifted path is the one to drive, so the planner tracks this corridor's centre."""

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: MoveOverSettings | None = None, name: str = "move-over") -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else MoveOverSettings()
        self.name = name

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The shifted corridor (and speed bound) over the horizon; None when no hazard is ahead.

        Parameters
        ----------
        context
            Ego state, road and the hazards beside the ego lane (``context.hazards``).

        Returns
        -------
        Envelope or None
            Finite lateral bounds only inside the passing zones, the speed bound only in the
            slow zones; None when the ego has passed every zone or none reaches the horizon.
        """
        st = self.settings
        start, end = context.ego_s_m, max(context.s_end_m, context.ego_s_m + _EPS_M)
        zones = [z for z in passing_zones(context.hazards, self.body_front_m, self.rear_overhang_m,
                                          st.margin_m, st.ramp_m) if z.end_m > start and z.start_m < end]
        if not zones:
            return None
        slow = [] if st.slow_speed_mps is None else [
            (z.hazard_front_m - st.slow_before_m - self.body_front_m,
             z.hazard_front_m + st.slow_after_m - self.body_front_m) for z in zones]
        edges = [e for z in zones for e in (z.start_m - _EPS_M, z.start_m, z.hold_start_m, z.hold_end_m,
                                            z.end_m, z.end_m + _EPS_M)]
        edges += [e for a, b in slow for e in (a - _EPS_M, a, b, b + _EPS_M)]
        n = max(2, int(np.ceil((end - start) / st.knot_spacing_m)) + 1)
        s = even_knots(start, end, n)
        extra = np.asarray(edges)
        s = sorted_unique(np.concatenate([s, extra[(extra > start) & (extra < end)]]))
        left = np.zeros(s.size)  # shift to the left, away from hazards on the right
        right = np.zeros(s.size)
        active = np.zeros(s.size, dtype=bool)
        for z in zones:
            weight = zone_weight(s, z)
            np.maximum(left if z.sign > 0 else right, weight * st.offset_m,
                       out=left if z.sign > 0 else right)
            active |= (s >= z.start_m) & (s <= z.end_m)
        offset = left - right
        half = 0.5 * self.width_m + st.band_m
        bounds = np.empty((4, s.size))
        bounds[0] = np.where(active, offset - half, -np.inf)
        bounds[1] = np.where(active, offset + half, np.inf)
        bounds[2] = 0.0
        bounds[3] = np.inf
        for a, b in slow:
            bounds[3, (s >= a) & (s <= b)] = st.slow_speed_mps
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)
