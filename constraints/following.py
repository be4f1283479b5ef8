"""Following a road user ahead in the ego's corridor: a speed bound from the Intelligent Driver Model.

The model is the Intelligent Driver Model (IDM) of Treiber, Hennecke and Helbing, "Congested
traffic states in empirical observations and microscopic simulations", Physical Review E 62,
1805 (2000). In equilibrium (no acceleration, the same speed as the lead) it keeps the gap

    s*(v) = (s0 + v T) / sqrt(1 - (v / v0)^delta)

(``s0`` the standstill gap, ``T`` the time gap, ``v0`` the desired speed, ``delta`` the
acceleration exponent).

The generator inverts it: at every position ``s`` ahead of the ego, the speed bound is the
equilibrium speed ``v_eq(g)`` of the gap ``g`` the ego's front bumper would leave there to the
lead's rear, with the lead where it is predicted to be when the ego, at its present speed,
arrives at ``s`` (:meth:`constraints.RoadUserTrack.positions`: constant velocity by default).
Behind a lead at ``v_l`` the bound is then flat at ``v_eq`` of the present gap, and the ego's
gap settles where ``v_eq(g) = v_l``: the IDM's ``s*(v_l)``. Closer than that (a lead cut in,
or the ego came up fast), the bound is no lower than what braking at the IDM's comfortable
deceleration from the present speed allows (``FollowingSettings.comfortable_decel_mps2``), so
the ego drops back instead of braking at once to ``v_eq``. A second bound keeps the ego able
to stop ``s0`` behind the lead should it brake now at ``brake_mps2`` (both brake at that rate,
so ``v^2 <= v_l^2 + 2 b (g - s0)``, in the spirit of the RSS safe distance of Shalev-Shwartz,
Shammah and Shashua, 2017, without a response time: the bound is re-planned every cycle). It
never binds in steady following and stops the ego ``s0`` behind a lead that stops. Where the
ego is already inside that distance behind a lead that, keeping its speed, would still leave
``s0`` while the ego brakes at ``b``, the bound asks for RSS's proper response, braking at
``b`` from now, and no harder.

The bound is written at the rear axle's position, and the MPC holds the rear axle to the
tightest bound over the stretch the body covers (``planner.mpc.qp.corridor_over_body``): behind
a stopped lead the ego therefore stands ``s0 + body_front_m`` from it (5.75 m for the generic
sedan), the room to pull out round a stopped car it will pass (docs/behaviours.md, "Standstill
gap behind a stopped lead"); where the bound is flat, in steady following, the gap is IDM's.

The lead is every road user (``context.extras["road_users"]``) that is not driving against
the ego, whose rear is ahead of the ego's front bumper and whose lateral span overlaps the strip
the body sweeps between the lane centre and where it is now (widened by ``lateral_margin_m``),
unless :func:`constraints.passing.pass_gap` finds room to pass it (:func:`constraints.passing.in_corridor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import newton

from constraints._arrays import even_knots
from constraints._body import require_body_dimensions
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from constraints.passing import PassingSettings, in_corridor, pass_gap
from constraints.road_users import RoadUserTrack
from preempt_base.validation import require_range

__all__ = ["FollowingGenerator", "FollowingSettings", "idm_equilibrium_gap_m", "idm_equilibrium_speed_mps"]


@dataclass(frozen=True)
class FollowingSettings:
    """Parameters of :class:`FollowingGenerator` (the IDM's, Treiber et al. 2000, for a city street)."""

    time_gap_s: float = 1.5
    """IDM time gap ``T`` [s]."""
    min_gap_m: float = 2.0
    """IDM standstill gap ``s0`` between the front bumper and the lead's rear [m]; the ego
    stands ``s0 + body_front_m`` behind a stopped lead (module docstring)."""
    exponent: float = 4.0
    """IDM acceleration exponent ``delta``."""
    desired_speed_mps: float = 30.0
    """IDM desired speed ``v0`` on a road without a speed limit; the limit otherwise [m/s]."""
    lateral_margin_m: float = 0.3
    """How far beside the body's strip a road user's flank still counts as in the corridor [m]."""
    brake_mps2: float = 3.0
    """Braking the stopping bound assumes of the lead and of the ego [m/s^2]."""
    comfortable_decel_mps2: float = 2.0
    """IDM's comfortable deceleration ``b``: closer than its steady-state gap to a lead, the
    ego's bound falls from its present speed no faster than this along its path, so that it
    drops back as a driver does instead of braking at once to the equilibrium speed; the
    stopping bound stays the hard one [m/s^2]."""
    knots: int = 16
    """Knots of the bound over the horizon."""

    def __post_init__(self) -> None:
        require_range("time_gap_s", self.time_gap_s, 0.0, 10.0, unit="s")
        require_range("min_gap_m", self.min_gap_m, 0.0, 50.0, unit="m")
        require_range("exponent", self.exponent, 1.0, 20.0, low_inclusive=True)
        require_range("desired_speed_mps", self.desired_speed_mps, 0.0, 70.0, unit="m/s")
        require_range("lateral_margin_m", self.lateral_margin_m, 0.0, 5.0, low_inclusive=True, unit="m")
        require_range("brake_mps2", self.brake_mps2, 0.0, 20.0, unit="m/s^2")
        require_range("comfortable_decel_mps2", self.comfortable_decel_mps2, 0.0, 20.0, unit="m/s^2")
        require_range("knots", self.knots, 2, 200, low_inclusive=True)


def idm_equilibrium_gap_m(speed_mps: float | np.ndarray, settings: FollowingSettings,
                          desired_speed_mps: float) -> np.ndarray:
    """The IDM's steady-state gap ``s*(v) = (s0 + v T) / sqrt(1 - (v/v0)^delta)`` [m] (inf at ``v0``).

    Parameters
    ----------
    speed_mps
        Speeds [m/s], a number or an array.
    settings
        The IDM's parameters (``s0``, ``T``, ``delta``).
    desired_speed_mps
        The IDM's desired speed ``v0`` [m/s].
    """
    v = np.asarray(speed_mps, dtype=float)
    ratio = np.clip(v / desired_speed_mps, 0.0, 1.0) ** settings.exponent
    with np.errstate(divide="ignore"):
        return (settings.min_gap_m + v * settings.time_gap_s) / np.sqrt(1.0 - ratio)


def idm_equilibrium_speed_mps(gap_m: np.ndarray, settings: FollowingSettings,
                              desired_speed_mps: float) -> np.ndarray:
    """The speed whose IDM steady-state gap is ``gap_m`` (0 at or below ``s0``) [m/s].

    The root of ``f(v) = g^2 (1 - (v/v0)^delta) - (s0 + v T)^2`` on ``[0, v0)``: ``f`` falls and is
    concave there, so Newton's method (SciPy's, vectorised over the gaps) started at ``v0``
    approaches the root from above without overshooting it.

    Parameters
    ----------
    gap_m
        Bumper-to-bumper gaps [m].
    settings
        The IDM's parameters (``s0``, ``T``, ``delta``).
    desired_speed_mps
        The IDM's desired speed ``v0`` [m/s].
    """
    g = np.asarray(gap_m, dtype=float)
    s0, t_gap, delta, v0 = settings.min_gap_m, settings.time_gap_s, settings.exponent, desired_speed_mps
    out = np.zeros_like(g)
    open_ = g > s0
    if not open_.any():
        return out
    gg = g[open_] ** 2

    def f(v: np.ndarray) -> np.ndarray:
        return gg * (1.0 - (v / v0) ** delta) - (s0 + v * t_gap) ** 2

    def df(v: np.ndarray) -> np.ndarray:
        return -gg * delta * v ** (delta - 1.0) / v0 ** delta - 2.0 * t_gap * (s0 + v * t_gap)

    root = newton(f, np.full(gg.shape, v0), fprime=df, tol=1e-9, maxiter=100)
    out[open_] = np.clip(root, 0.0, v0)
    return out


_PASSING = PassingSettings()
"""The default judgement of room to pass."""


class FollowingGenerator:
    """Speed bound behind a road user ahead in the ego's corridor (module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Body width [m].
    settings
        The IDM's parameters.
    passing
        How :func:`constraints.passing.pass_gap` judges room to pass (a lead it can pass is not
        followed); None follows every lead.
    """

    name = "following"
    hard = False

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: FollowingSettings | None = None,
                 passing: PassingSettings | None = _PASSING) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else FollowingSettings()
        self.passing = passing

    def leads(self, context: ConstraintContext) -> list[RoadUserTrack]:
        """The road users this generator follows in ``context``.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        front = context.ego_s_m + self.body_front_m
        out = []
        for track in context.road_users:
            rear = track.s_m - 0.5 * track.length_m
            if track.name == "pedestrian":
                continue  # the emergency generator's: it stops for every visible one in the path
            if track.vs_mps < -0.2 or rear < front - 0.5 or rear > context.s_end_m + self.body_front_m:
                continue
            if not in_corridor(track, context, self.width_m, self.settings.lateral_margin_m):
                continue
            if self.passing is not None and pass_gap(context, track, self.body_front_m,
                                                     self.rear_overhang_m, self.width_m,
                                                     self.passing) is not None:
                continue
            out.append(track)
        return out

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The speed bound behind the leads, or None when there is none.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        leads = self.leads(context)
        if not leads:
            return None
        st = self.settings
        limit = context.layout.speed_limit_mps
        v0 = float(limit) if math.isfinite(limit) else st.desired_speed_mps
        s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
        s = even_knots(context.ego_s_m, s_end, st.knots)
        # A knot where each lead's stopping bound reaches zero: between two even knots a linear
        # look-up of the square-root bound would let the ego creep past its stop point.
        stops = np.array([lead.s_m - 0.5 * lead.length_m + max(lead.vs_mps, 0.0) ** 2 / (2.0 * st.brake_mps2)
                          - self.body_front_m - st.min_gap_m for lead in leads])
        stops = stops[(stops > s[0]) & (stops < s[-1])]
        if stops.size:
            s = np.union1d(s, stops)
        front = s + self.body_front_m
        arrival = (s - context.ego_s_m) / max(context.ego_speed_mps, 0.5)
        speed = np.full(s.size, np.inf)
        # How fast the ego may still be at each knot braking comfortably from its speed now. These
        # floors are about the rear axle's own path, and the MPC reads a bound ``body_front_m``
        # ahead of the rear axle (the tightest over the body's stretch): written one body front
        # further on, the rear axle meets them where they are meant, instead of a harder brake at
        # once (a floor read early asked for 8 m/s from 8.8 m/s at the first knot, 10 m/s^2).
        travelled = np.maximum(s - context.ego_s_m - self.body_front_m, 0.0)
        comfortable = np.sqrt(np.maximum(context.ego_speed_mps ** 2
                                         - 2.0 * st.comfortable_decel_mps2 * travelled, 0.0))
        responding = np.sqrt(np.maximum(context.ego_speed_mps ** 2
                                        - 2.0 * st.brake_mps2 * travelled, 0.0))
        for lead in leads:
            rear_s, _d = lead.positions(arrival)
            gap = rear_s - 0.5 * lead.length_m - front
            v_lead = max(lead.vs_mps, 0.0)
            # Where the ego stands s0 behind the lead should both brake at b from now.
            stop_gap = (lead.s_m - 0.5 * lead.length_m + v_lead * v_lead / (2.0 * st.brake_mps2)
                        - front - st.min_gap_m)
            stopping = np.sqrt(2.0 * st.brake_mps2 * np.maximum(stop_gap, 0.0))
            # Already closer than that (a lead cut in, the scene starts so) behind a lead that
            # keeps its speed: the proper response of the RSS rule, braking at b from now and
            # not harder (braking harder than needed is what gets a car hit from behind), as
            # long as that keeps s0 to the lead as it drives now; a stopped or slow lead ahead
            # keeps the hard bound.
            closing = max(context.ego_speed_mps - v_lead, 0.0)
            gap_now = lead.s_m - 0.5 * lead.length_m - (context.ego_s_m + self.body_front_m)
            if gap_now - closing * closing / (2.0 * st.brake_mps2) >= st.min_gap_m:
                np.maximum(stopping, responding, out=stopping)
            np.minimum(speed, np.maximum(idm_equilibrium_speed_mps(gap, st, v0), comfortable), out=speed)
            np.minimum(speed, stopping, out=speed)
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1], bounds[2], bounds[3] = -np.inf, np.inf, 0.0, speed
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)
