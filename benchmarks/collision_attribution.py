"""Who drove into whom: a rear-end collision by a replayed road user is not the ego's doing.

CommonRoad replays its recorded (or simulated) road users along their file trajectories: they
do not react to the ego. A planner that stops for a pedestrian, or brakes gently behind a
parked car, is then driven into from behind by a recorded car that followed a ghost of the
recorded ego. CommonRoad's collision checker reports that as a collision like any other; the
project reports it next to that raw verdict as ``hit from behind by <kind> <id>``.

The rule (also in ``docs/commonroad.md``), evaluated at the first grid step of contact with
the road user, in the ego's frame (origin at the rear axle, x along the ego's heading):

1. **behind**: the road user's centre lies behind the ego's rear axle (``x < 0``);
2. **closing from behind**: the road user's velocity along the ego's heading exceeds the
   ego's speed (it was catching up, the ego was not reversing into it);
3. **no brake check**: over the last :data:`BRAKING_WINDOW_S` seconds before contact the ego's
   speed fell by at most :data:`MAX_DECELERATION_MPS2` times that window (a stationary ego
   qualifies; a hard stop right in front of a follower does not).

A contact that breaks any of the three is the ego's (``caused_by_ego``). A road user without a
velocity at that step (a static obstacle, an occupancy set) never qualifies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from preempt_base import InvalidInputError

__all__ = ["BRAKING_WINDOW_S", "MAX_DECELERATION_MPS2", "ContactAttribution", "attribute_contact"]

MAX_DECELERATION_MPS2 = 3.5
"""Mean deceleration of the ego over :data:`BRAKING_WINDOW_S` up to which a rear-end contact is
the follower's [m/s^2]: firm but ordinary braking, the mean deceleration ISO 15622 allows an
adaptive cruise control at speed; a follower keeping a usual gap stops behind it."""

BRAKING_WINDOW_S = 1.0
"""Window before the contact over which the ego's deceleration is measured [s]: about a
driver's reaction time, the time a follower has to notice the ego braking."""


@dataclass(frozen=True)
class ContactAttribution:
    """The rule's three tests for one contact, and what they conclude."""

    obstacle_id: int
    """CommonRoad id of the road user touched."""
    kind: str
    """Its CommonRoad obstacle type (``car``, ``truck``, ...)."""
    time_s: float
    """Time of the first contact, from the start of the episode [s]."""
    behind_m: float
    """The road user's centre along the ego's heading from the rear axle [m] (negative: behind)."""
    closing_mps: float
    """Its velocity along the ego's heading minus the ego's speed [m/s] (positive: catching up;
    NaN: the road user has no velocity at that step)."""
    ego_deceleration_mps2: float
    """The ego's mean deceleration over the window before contact [m/s^2]."""

    def __post_init__(self) -> None:
        for name in ("time_s", "behind_m", "ego_deceleration_mps2"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InvalidInputError(f"ContactAttribution.{name} must be finite, got {value}")

    @property
    def hit_from_behind(self) -> bool:
        """All three tests hold: the road user drove into the ego from behind."""
        return (self.behind_m < 0.0 and math.isfinite(self.closing_mps) and self.closing_mps > 0.0
                and self.ego_deceleration_mps2 <= MAX_DECELERATION_MPS2)

    @property
    def caused_by_ego(self) -> bool:
        """Not :attr:`hit_from_behind`."""
        return not self.hit_from_behind

    @property
    def verdict(self) -> str:
        """``hit from behind by <kind> <id>``, or ``ego hit <kind> <id>``."""
        if self.hit_from_behind:
            return f"hit from behind by {self.kind} {self.obstacle_id}"
        return f"ego hit {self.kind} {self.obstacle_id}"


def attribute_contact(obstacle_id: int, kind: str, time_s: float, ego_times_s: np.ndarray,
                      ego_states: np.ndarray, other_xy_m: tuple[float, float],
                      other_velocity_mps: tuple[float, float] | None) -> ContactAttribution:
    """Apply the module's rule to one contact.

    Parameters
    ----------
    obstacle_id, kind
        The road user touched (CommonRoad id and obstacle type).
    time_s
        Time of the first contact [s], within ``ego_times_s``.
    ego_times_s, ego_states
        The episode: times [s] and rows ``(x_m, y_m, heading_rad, speed_mps, ...)`` of the rear
        axle, as :class:`~benchmarks.episode_log.EpisodeLog` holds them.
    other_xy_m
        The road user's centre at the contact [m].
    other_velocity_mps
        Its velocity ``(vx, vy)`` [m/s] at the contact, None when the file gives none.
    """
    times = np.asarray(ego_times_s, dtype=float)
    states = np.asarray(ego_states, dtype=float)
    if times.ndim != 1 or states.ndim != 2 or states.shape[0] != times.size or states.shape[1] < 4:
        raise InvalidInputError("ego_times_s must be (n,) and ego_states (n, >= 4) with the same n, "
                                f"got {times.shape} and {states.shape}")
    if not times[0] - 1e-9 <= time_s <= times[-1] + 1e-9:
        raise InvalidInputError(f"time_s {time_s} lies outside the episode [{times[0]}, {times[-1]}] s")
    heading = float(np.interp(time_s, times, np.unwrap(states[:, 2])))
    x, y, speed = (float(np.interp(time_s, times, states[:, i])) for i in (0, 1, 3))
    forward = np.array([math.cos(heading), math.sin(heading)])
    behind = float(np.dot(np.asarray(other_xy_m, dtype=float) - (x, y), forward))
    closing = math.nan
    if other_velocity_mps is not None and all(math.isfinite(v) for v in other_velocity_mps):
        closing = float(np.dot(np.asarray(other_velocity_mps, dtype=float), forward)) - speed
    # The window starts with the episode when the contact comes earlier than the window's length.
    start = max(float(times[0]), time_s - BRAKING_WINDOW_S)
    span = time_s - start
    speed_before = float(np.interp(start, times, states[:, 3]))
    deceleration = (speed_before - speed) / span if span > 0.0 else 0.0
    return ContactAttribution(obstacle_id=int(obstacle_id), kind=str(kind), time_s=float(time_s),
                              behind_m=behind, closing_mps=closing, ego_deceleration_mps2=deceleration)
