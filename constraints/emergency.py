"""Emergency envelope for a pedestrian who has become visible on or towards the ego's path.

Pedestrians reach the generator through ``ConstraintContext.extras["pedestrians"]``: a
sequence of objects with ``s_m``, ``d_m``, ``vd_mps`` and ``width_m`` (the diameter), such as
``scenarios.ObservedObject``, or :class:`PedestrianObservation`. Only perceived pedestrians
count (the generator never sees a hidden one). A pedestrian is a threat when it is on the
road, or walking towards it, and ahead of the ego's front bumper. For each threat the
generator

1. asks to **stop** whenever a stop short of the pedestrian's near edge is physically
   possible: the ego covers ``v t_l + v^2 / (2 a)`` (``t_l`` = ``latency_s``, ``a`` =
   ``decel_mps2``) before it stands, and that must be shorter than the gap from its front
   bumper to the pedestrian's near edge. The stop line is ``margin_m`` before the pedestrian
   when braking at ``a`` still reaches it, else where braking at ``a`` from now ends (a car
   creeping up to a pedestrian still stops, with the gap physics leaves it). The speed bound
   falls to zero at the stop line along ``v = sqrt(2 a (s_stop - s_front))``, so the low level
   brakes as hard as it must and no harder, in a straight line (within
   ``straight_braking_margin_m`` of where it is; otherwise the low level could "slow down"
   along ``s`` by turning away);
2. when stopping is impossible, it asks instead to **swerve within the road** at no more than
   the current speed, but only when a swerve is feasible: the lateral shift the body needs
   before its front reaches the pedestrian must be within :meth:`EmergencyGenerator.swerve_reach_m`
   (a curvature ramp limited by ``swerve_curvature_rate_1pms``, then a lateral acceleration of
   at most ``swerve_lateral_accel_mps2``). Over the stretch where the body would meet the
   pedestrian, the lateral corridor excludes the strip the pedestrian can occupy until the ego
   has passed, on whichever side leaves room for the body inside the road edges, parked hazards
   and oncoming cars (the side away from the pedestrian's walking direction first);
3. otherwise (no stop, no feasible swerve) it brakes as hard as it can in a straight line,
   which sheds the most speed before an impact that cannot be avoided.

While a visible pedestrian is a threat the speed bound never exceeds the current speed: the
ego never accelerates towards it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints.context import ConstraintContext, HazardLike, OncomingLike
from constraints.envelope import Envelope
from preempt_base.validation import require_finite, require_range

__all__ = ["EmergencyGenerator", "EmergencySettings", "PedestrianObservation"]


@dataclass(frozen=True)
class PedestrianObservation:
    """A perceived pedestrian in the road frame."""

    s_m: float
    """Position along the road [m]."""
    d_m: float
    """Lateral position, positive left [m]."""
    vd_mps: float = 0.0
    """Lateral velocity, positive left [m/s]."""
    radius_m: float = 0.3
    """Radius of its footprint [m]."""


@dataclass(frozen=True)
class EmergencySettings:
    """Parameters of the emergency generator."""

    decel_mps2: float = 8.0
    """Deceleration the ego can brake with in an emergency, positive [m/s^2]."""
    margin_m: float = 1.0
    """Distance to keep between the front bumper and a pedestrian when stopping, where braking
    at ``decel_mps2`` still reaches it; otherwise the stop line is where that braking ends [m]."""
    latency_s: float = 0.1
    """Time from this cycle to the braking taking effect (one control period, the command is
    held for it), used to judge whether a stop is still possible [s]."""
    swerve_lateral_accel_mps2: float = 4.0
    """Lateral acceleration a swerve may use, for its feasibility [m/s^2]."""
    swerve_curvature_rate_1pms: float = 0.2
    """How fast the path curvature can build up (steering rate over wheelbase) [1/(m s)]."""
    lateral_margin_m: float = 0.5
    """Clearance between the body and the pedestrian's strip when swerving [m]."""
    road_margin_m: float = 0.2
    """Clearance of the road edges when swerving [m]."""
    curb_threat_m: float = 0.5
    """A standing pedestrian counts as a threat within this distance of the road edge [m]."""
    straight_braking_margin_m: float = 0.4
    """When stopping, the body stays within this much of where it is now, on either side [m]."""
    knot_spacing_m: float = 2.0
    """Spacing of the envelope's knots [m]."""

    def __post_init__(self) -> None:
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")
        for name in ("margin_m", "lateral_margin_m", "road_margin_m", "curb_threat_m",
                     "straight_braking_margin_m"):
            require_range(name, getattr(self, name), 0.0, 20.0, low_inclusive=True, unit="m")
        require_range("knot_spacing_m", self.knot_spacing_m, 0.0, 50.0, unit="m")
        require_range("latency_s", self.latency_s, 0.0, 5.0, low_inclusive=True, unit="s")
        require_range("swerve_lateral_accel_mps2", self.swerve_lateral_accel_mps2, 0.0, 30.0,
                      unit="m/s^2")
        require_range("swerve_curvature_rate_1pms", self.swerve_curvature_rate_1pms, 0.0, 10.0,
                      unit="1/(m s)")


class EmergencyGenerator:
    """Stop-or-swerve envelope for visible pedestrians (see the module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Ego body width [m].
    settings
        Thresholds and margins.
    """

    name = "emergency"

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: EmergencySettings | None = None) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else EmergencySettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The emergency envelope for the pedestrians in ``context.extras["pedestrians"]``.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        # Pedestrian observations, or perceived objects with s_m, d_m, vd_mps and width_m.
        observed = cast("Sequence[Any]", context.extras.get("pedestrians", ()))
        if not observed:
            return None
        pedestrians = [p if isinstance(p, PedestrianObservation) else
                       PedestrianObservation(float(p.s_m), float(p.d_m), float(p.vd_mps),
                                             0.5 * float(p.width_m)) for p in observed]
        layout = context.layout
        return self.envelope(context.ego_s_m, context.ego_d_m, context.ego_speed_mps, context.s_end_m,
                             pedestrians, layout.right_edge_d_m, layout.left_edge_d_m,
                             context.all_hazards, context.oncoming)

    def threats(self, ego_s_m: float, pedestrians: Sequence[PedestrianObservation],
                road_right_m: float, road_left_m: float) -> list[PedestrianObservation]:
        """The pedestrians ahead that are on the road or walking towards it.

        Parameters
        ----------
        ego_s_m
            The ego's rear axle along the road [m].
        pedestrians
            The pedestrians perceived.
        road_right_m
            Lateral offset of the road's right edge [m].
        road_left_m
            Lateral offset of the road's left edge [m].
        """
        st = self.settings
        out = []
        for p in pedestrians:
            if p.s_m + p.radius_m < ego_s_m + self.body_front_m:
                continue  # behind the front bumper
            on_road = road_right_m - st.curb_threat_m <= p.d_m <= road_left_m + st.curb_threat_m
            towards = (p.d_m < road_right_m and p.vd_mps > 0.0) or (p.d_m > road_left_m and p.vd_mps < 0.0)
            if on_road or towards:
                out.append(p)
        return out

    def swerve_reach_m(self, speed_mps: float, distance_m: float) -> float:
        """Lateral shift the body can make before it has travelled ``distance_m`` at ``speed_mps`` [m].

        The path curvature builds up at ``swerve_curvature_rate_1pms`` per second after
        ``latency_s`` (lateral offset ``v^2 c t^3 / 6``), and the lateral acceleration stays
        within ``swerve_lateral_accel_mps2`` (offset ``a t^2 / 2``); the smaller one counts.

        Parameters
        ----------
        speed_mps
            The ego's speed [m/s].
        distance_m
            Distance travelled along the road [m].
        """
        st = self.settings
        speed = max(float(speed_mps), 0.0)
        if speed <= 0.0 or distance_m <= 0.0:
            return 0.0
        t = max(distance_m / speed - st.latency_s, 0.0)
        ramp = speed * speed * st.swerve_curvature_rate_1pms * t**3 / 6.0
        return float(min(ramp, 0.5 * st.swerve_lateral_accel_mps2 * t * t))

    def stop_possible(self, speed_mps: float, gap_m: float) -> bool:
        """Whether the ego can stand before covering ``gap_m`` (latency, then ``decel_mps2``).

        Parameters
        ----------
        speed_mps
            The ego's speed [m/s].
        gap_m
            Distance from the front bumper to the conflict [m].
        """
        st = self.settings
        speed = max(float(speed_mps), 0.0)
        return gap_m > 0.0 and speed * st.latency_s + speed * speed / (2.0 * st.decel_mps2) < gap_m

    def envelope(self, ego_s_m: float, ego_d_m: float, ego_speed_mps: float, s_end_m: float,
                 pedestrians: Sequence[PedestrianObservation], road_right_m: float,
                 road_left_m: float, hazards: Sequence[HazardLike] = (),
                 oncoming: Sequence[OncomingLike] = ()) -> Envelope | None:
        """The emergency envelope from ``ego_s_m`` to ``s_end_m``, or None without a threat.

        ``hazards`` (objects with ``s_m``, ``d_m``, ``length_m``, ``width_m``) narrow the room
        for a swerve: where one stands next to the conflict zone, its flank replaces the road edge;
        so do ``oncoming`` cars (with ``s_m``, ``d_m``, ``vs_mps``, ``length_m``, ``width_m``) that
        reach the zone before the ego has passed it.

        Parameters
        ----------
        ego_s_m
            The ego's rear axle along the road [m].
        ego_d_m
            The ego's lateral offset [m], positive left.
        ego_speed_mps
            The ego's speed [m/s].
        s_end_m
            End of the horizon along the road [m].
        pedestrians
            The pedestrians perceived.
        road_right_m
            Lateral offset of the road's right edge [m].
        road_left_m
            Lateral offset of the road's left edge [m].
        hazards
            Standing vehicles that narrow the room for a swerve.
        oncoming
            Oncoming cars that narrow the room for a swerve.
        """
        require_finite("ego_s_m", ego_s_m)
        require_finite("s_end_m", s_end_m)
        threats = self.threats(ego_s_m, pedestrians, road_right_m, road_left_m)
        if not threats:
            return None
        st = self.settings
        speed = max(float(ego_speed_mps), 0.0)
        front_now = ego_s_m + self.body_front_m
        braking_m = speed * speed / (2.0 * st.decel_mps2)

        def stop_line(p: PedestrianObservation) -> float:
            # margin_m where braking at decel_mps2 still reaches it, else where that braking ends
            near = p.s_m - p.radius_m
            return near - min(st.margin_m, max(near - front_now - braking_m, 0.0))

        n = max(2, int(np.ceil((s_end_m - ego_s_m) / st.knot_spacing_m)) + 1)
        s_end = max(s_end_m, ego_s_m + 1e-3)
        s = even_knots(ego_s_m, s_end, n)
        # Knots at every stop line and conflict-zone edge, so interpolation keeps them exact.
        extra = []
        for p in threats:
            zone_start = p.s_m - p.radius_m - self.body_front_m
            zone_end = p.s_m + p.radius_m + self.rear_overhang_m
            extra += [stop_line(p) - self.body_front_m, zone_start - 1e-3, zone_start, zone_end,
                      zone_end + 1e-3]
        extra_arr = np.asarray(extra)
        s = sorted_unique(np.concatenate([s, extra_arr[(extra_arr > ego_s_m) & (extra_arr < s_end)]]))
        n = s.size
        front = s + self.body_front_m
        # Rows: lateral lower, lateral upper, speed lower, speed upper (never faster than now
        # towards a visible pedestrian), narrowed in place below.
        bounds = np.empty((4, n))
        bounds[0], bounds[1], bounds[2], bounds[3] = -np.inf, np.inf, 0.0, speed
        lower, upper, speed_hi = bounds[0], bounds[1], bounds[3]
        half = 0.5 * self.width_m
        for p in threats:
            stop_profile = np.sqrt(2.0 * st.decel_mps2 * np.maximum(stop_line(p) - front, 0.0))
            if self.stop_possible(speed, p.s_m - p.radius_m - front_now):
                # Brake in a straight line. Without a lateral bound the low level could "slow
                # down" along s by turning away (s advances at v cos(psi)).
                np.minimum(speed_hi, stop_profile, out=speed_hi)
                np.maximum(lower, ego_d_m - half - st.straight_braking_margin_m, out=lower)
                np.minimum(upper, ego_d_m + half + st.straight_braking_margin_m, out=upper)
                continue
            # Swerve: the strip the pedestrian can cover until the ego has passed it.
            t_pass = (p.s_m + p.radius_m + self.rear_overhang_m - ego_s_m) / max(speed, 0.5)
            reach = p.d_m + p.vd_mps * np.array([0.0, t_pass])
            strip_lo = float(reach.min()) - p.radius_m - st.lateral_margin_m
            strip_hi = float(reach.max()) + p.radius_m + st.lateral_margin_m
            zone_lo = p.s_m - p.radius_m - self.body_front_m - self.rear_overhang_m
            zone_hi = p.s_m + p.radius_m + self.body_front_m + self.rear_overhang_m
            right_edge, left_edge = road_right_m, road_left_m
            for h in hazards:
                if h.s_m + 0.5 * h.length_m >= zone_lo and h.s_m - 0.5 * h.length_m <= zone_hi:
                    if h.d_m < p.d_m:
                        right_edge = max(right_edge, h.d_m + 0.5 * h.width_m)
                    else:
                        left_edge = min(left_edge, h.d_m - 0.5 * h.width_m)
            for car in oncoming:
                # An oncoming car that reaches the conflict zone before the ego has passed it
                # closes that side of the road.
                near_end = car.s_m - 0.5 * car.length_m - abs(car.vs_mps) * t_pass
                if near_end <= zone_hi and car.s_m + 0.5 * car.length_m >= zone_lo:
                    if car.d_m > p.d_m:
                        left_edge = min(left_edge, car.d_m - 0.5 * car.width_m)
                    else:
                        right_edge = max(right_edge, car.d_m + 0.5 * car.width_m)
            room_left = (left_edge - st.road_margin_m) - strip_hi
            room_right = strip_lo - (right_edge + st.road_margin_m)
            reach_m = self.swerve_reach_m(speed, p.s_m - p.radius_m - front_now)
            shift = {"left": strip_hi - (ego_d_m - half), "right": (ego_d_m + half) - strip_lo}
            sides = ["left", "right"] if p.vd_mps <= 0.0 else ["right", "left"]
            zone = (front >= p.s_m - p.radius_m) & (s - self.rear_overhang_m <= p.s_m + p.radius_m)
            for side in sides:
                # A swerve keeps the speed (no faster): braking to a stop half-way through it
                # would leave the car standing in the other lane.
                if shift[side] > reach_m:
                    continue  # the car cannot get there in time
                if side == "left" and room_left >= self.width_m:
                    np.maximum(lower, strip_hi, out=lower, where=zone)
                    break
                if side == "right" and room_right >= self.width_m:
                    np.minimum(upper, strip_lo, out=upper, where=zone)
                    break
            else:  # no stop and no feasible swerve: brake hardest in a straight line
                np.minimum(speed_hi, stop_profile, out=speed_hi)
                np.maximum(lower, ego_d_m - half - st.straight_braking_margin_m, out=lower)
                np.minimum(upper, ego_d_m + half + st.straight_braking_margin_m, out=upper)
        # The knots lie inside the finite horizon (a NaN one fails both comparisons above),
        # sorted once each: only the bounds need the scan for NaN.
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)
