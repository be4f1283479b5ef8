"""Yielding to road users whose predicted path crosses or enters the ego's path within the horizon.

Each road user of ``context.extras["road_users"]`` is predicted over the horizon
(:meth:`constraints.RoadUserTrack.positions`: the source's ``predicted`` path when it has one,
else constant velocity from what is perceived now) at ``dt_s`` steps. The ego's path is the
strip its body sweeps on the lane centre, widened by ``lateral_margin_m``. A road user is a
*conflict* when its footprint enters that strip ahead of the ego's front bumper at some
predicted time, and the ego, driving on at its speed (at least ``min_speed_mps``), would be in
the stretch it occupies there within ``time_margin_s`` of it: a car crossing at a junction, a
cyclist swerving into the lane, an oncoming car in the ego's lane. For each conflict the speed
bound stops the body short of the nearest edge of that occupancy,

    v <= sqrt(2 a (s_conflict - margin - s_front)),

with ``a = decel_mps2``, and is zero from there on.

A road user already in the strip and moving along it (staying in it, or, no slower than the
ego, heading within about 27 degrees of the road's direction, as a car ahead that turns off
does) is the :class:`constraints.FollowingGenerator`'s;
a pedestrian without a predicted path is the :class:`constraints.EmergencyGenerator`'s (it
stops or swerves for every visible one), so only pedestrians with a trajectory are yielded to
here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints._body import require_body_dimensions
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from constraints.road_users import RoadUserTrack
from preempt_base.validation import require_range

__all__ = ["YieldingGenerator", "YieldingSettings"]


@dataclass(frozen=True)
class YieldingSettings:
    """Parameters of :class:`YieldingGenerator`."""

    decel_mps2: float = 4.0
    """Deceleration of the stopping profile [m/s^2]."""
    margin_m: float = 2.0
    """Distance kept between the front bumper and the conflict [m]."""
    lateral_margin_m: float = 0.5
    """How far beside the body's strip a road user's flank already counts as in the ego's path [m]."""
    time_margin_s: float = 1.5
    """The ego yields when it would be in the conflict's stretch within this long of the road user [s]."""
    min_speed_mps: float = 3.0
    """Speed the ego's arrival is timed at when it is slower (waiting at a stop) [m/s]."""
    dt_s: float = 0.25
    """Step of the prediction [s]."""

    def __post_init__(self) -> None:
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")
        for name in ("margin_m", "lateral_margin_m"):
            require_range(name, getattr(self, name), 0.0, 20.0, low_inclusive=True, unit="m")
        require_range("time_margin_s", self.time_margin_s, 0.0, 30.0, low_inclusive=True, unit="s")
        require_range("min_speed_mps", self.min_speed_mps, 0.0, 30.0, unit="m/s")
        require_range("dt_s", self.dt_s, 0.0, 5.0, unit="s")


def _may_enter(track: RoadUserTrack, t_last_s: float, lo_m: float, hi_m: float) -> bool:
    """Whether ``track`` may enter the strip ``(lo_m, hi_m)`` [m] within ``t_last_s`` [s].

    False when, at constant velocity, it stays beside the strip on one side at both ends of a
    prediction from 0 to ``t_last_s``.
    The same expressions as the arrays of :meth:`YieldingGenerator._conflicts` at those times,
    so False only where those find the footprint outside the strip at every step (True for a
    track that crosses it, even between two steps: the arrays decide those).
    """
    half = 0.5 * track.width_m
    start = track.d_m + track.vd_mps * 0.0
    end = track.d_m + track.vd_mps * t_last_s
    return max(start, end) + half > lo_m and min(start, end) - half < hi_m


class YieldingGenerator:
    """Speed bound that stops short of predicted conflicts (module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    width_m
        Body width [m].
    settings
        Braking, margins and the prediction step.
    """

    name = "yielding"
    hard = False

    def __init__(self, body_front_m: float, rear_overhang_m: float, width_m: float,
                 settings: YieldingSettings | None = None) -> None:
        self.body_front_m, self.rear_overhang_m, self.width_m = require_body_dimensions(
            body_front_m, rear_overhang_m, width_m)
        self.settings = settings if settings is not None else YieldingSettings()

    def conflict_m(self, context: ConstraintContext, track: RoadUserTrack) -> float | None:
        """Where the road user's predicted occupancy of the ego's path begins (nearest edge) [m], or None.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        track
            The road user.
        """
        found = self._conflicts(context, (track,))
        return found[0] if found else None

    def _conflicts(self, context: ConstraintContext, tracks: tuple[RoadUserTrack, ...]) -> list[float]:
        """The conflicts' nearest edges [m] of the tracks that are conflicts (module docstring)."""
        st = self.settings
        # The lane's own path (the body on the lane centre): an ego swinging out past a parked
        # car meets oncoming traffic through the obstacle and passing generators instead.
        hi = 0.5 * self.width_m + st.lateral_margin_m
        lo = -hi
        front = context.ego_s_m + self.body_front_m
        speed = max(context.ego_speed_mps, st.min_speed_mps)
        body = self.body_front_m + self.rear_overhang_m
        t = np.arange(0.0, context.horizon_s + 0.5 * st.dt_s, st.dt_s)
        # A track at constant velocity whose footprint is beside the strip on the same side at
        # both ends of the prediction is beside it throughout (its offset d + vd t is monotone in
        # t, in floating point too: a rounded product and a rounded sum), so it can be no
        # conflict: left out before the arrays (the oncoming cars of a two-way road, every cycle).
        t_last = float(t[-1])
        tracks = tuple(tr for tr in tracks
                       if tr.predicted is not None
                       or (tr.name != "pedestrian" and _may_enter(tr, t_last, lo, hi)))
        if not tracks:
            return []
        # Every track at once on the prediction's time grid (rows: tracks).
        constant = [tr for tr in tracks if tr.predicted is None]
        rows = np.array([[tr.s_m, tr.d_m, tr.vs_mps, tr.vd_mps, tr.length_m, tr.width_m] for tr in constant])
        s_parts, d_parts, size_parts = [], [], []
        if constant:
            s_parts.append(rows[:, :1] + rows[:, 2:3] * t)
            d_parts.append(rows[:, 1:2] + rows[:, 3:4] * t)
            size_parts.append(rows[:, 4:6])
        for tr in tracks:
            if tr.predicted is not None:
                s_k, d_k = tr.positions(t)
                s_parts.append(s_k[None, :])
                d_parts.append(d_k[None, :])
                size_parts.append(np.array([[tr.length_m, tr.width_m]]))
        if len(s_parts) == 1:  # the usual case, one kind of track: its rows as they are
            s, d, size = s_parts[0], d_parts[0], size_parts[0]
        else:
            s, d, size = np.vstack(s_parts), np.vstack(d_parts), np.vstack(size_parts)
        ordered = constant + [tr for tr in tracks if tr.predicted is not None]  # the rows' order
        vs = np.array([tr.vs_mps for tr in ordered])
        vd = np.array([tr.vd_mps for tr in ordered])
        half_len, half_w = 0.5 * size[:, :1], 0.5 * size[:, 1:2]
        inside = (d + half_w > lo) & (d - half_w < hi)
        # In the path now and moving along it: a lead to follow, whether it stays (straight on)
        # or, no slower than the ego, heads out of the path (a car ahead turning off: at constant
        # velocity it drifts out of the strip, which is no reason to stop behind where it is now).
        # "Along" is within about 27 degrees of the road's direction (vs > 2 |vd|). A road user
        # crossing the path now (vd large) stays a conflict, and so does a slower one heading out:
        # the ego reaches it while it turns, and may be passing it (the passing generator then
        # does not follow it), so its path across the ego's is what must be kept clear.
        heading_out = (vs > 2.0 * np.abs(vd)) & (vs >= context.ego_speed_mps)
        along = (vs >= -0.2) & (inside.all(axis=1) | heading_out)
        lead = inside[:, 0] & along
        near, far = s - half_len, s + half_len
        ahead = inside & (far > front) & ~lead[:, None]
        out = []
        for i in np.flatnonzero(ahead.any(axis=1)):
            mask = ahead[i]
            c_lo, c_hi = float(near[i][mask].min()), float(far[i][mask].max())
            t_in, t_out = float(t[mask].min()), float(t[mask].max())
            ego_in = max(c_lo - front, 0.0) / speed
            ego_out = (c_hi + body - front) / speed
            # The ego clears the stretch before it comes, or it is gone before the ego.
            if not (ego_out + st.time_margin_s < t_in or ego_in - st.time_margin_s > t_out):
                out.append(c_lo)
        return out

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The stopping bound before the nearest conflict, or None without conflicts.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        users = context.road_users
        conflicts = self._conflicts(context, tuple(users))
        if not conflicts:
            return None
        st = self.settings
        stop = min(conflicts) - st.margin_m - self.body_front_m  # rear-axle position
        s_end = max(context.s_end_m, context.ego_s_m + 1e-3)
        last = min(max(stop, context.ego_s_m), s_end)
        s = sorted_unique(np.concatenate([even_knots(context.ego_s_m, s_end, 16), [last]]))
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1], bounds[2] = -np.inf, np.inf, 0.0
        bounds[3] = np.sqrt(2.0 * st.decel_mps2 * np.maximum(stop - s, 0.0))
        return Envelope._from_rows(s, bounds, self.name, knots_checked=not math.isnan(stop))
