"""Rule-based occlusion speed limit: be able to stop within the distance you can see.

A parked hazard on the ego's side can hide a pedestrian who steps out just ahead of its front
end. Until the ego's front bumper has passed that point, the *visible distance* ``d`` is the
road length from the front bumper to it; the rule caps the speed so that the ego, reacting
after ``t_r`` and then braking at ``a``, stops within ``d``:

    v_max(d) = -a t_r + sqrt(a^2 t_r^2 + 2 a d)

(from ``v t_r + v^2 / (2 a) = d``), floored at a small creep speed so the ego still passes the
hazard (at the creep speed the stopping distance is a few decimetres). This is the classic
conservative baseline; it knows nothing about how people actually drive past hazards.

With ``walking_speed_mps > 0`` the rule also credits the time a hidden pedestrian needs to walk
into the car's path: stepping out at the hazard's lane-side flank, it needs
``t_w = gap / w`` to cover the lateral ``gap`` to the body's near side, and a car that clears
the conflict zone (``d`` plus ``clearing_length_m``) before then is safe without stopping:

    v_max(d) = max(v_stop(d), (d + L_clear) / t_w)

The parameters are tuned against the closed-loop benchmark (a collision-rate vs travel-time
Pareto front, ``preempt bench closed-loop --tune-rule``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from constraints._arrays import even_knots, sorted_unique
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from preempt_base.validation import require_range

__all__ = ["OcclusionSpeedLimitGenerator", "OcclusionSpeedLimitSettings", "stopping_speed_limit_mps"]


def stopping_speed_limit_mps(visible_distance_m: np.ndarray | float, decel_mps2: float,
                             reaction_time_s: float) -> np.ndarray:
    """Largest speed from which the ego stops within the visible distance [m/s].

    ``v = -a t_r + sqrt(a^2 t_r^2 + 2 a d)``; negative distances count as zero.

    Parameters
    ----------
    visible_distance_m
        Distance the ego can see clear ahead [m].
    decel_mps2
        Braking deceleration [m/s^2].
    reaction_time_s
        Time before braking begins [s].
    """
    d = np.maximum(np.asarray(visible_distance_m, dtype=float), 0.0)
    a, tr = float(decel_mps2), float(reaction_time_s)
    return -a * tr + np.sqrt(a * a * tr * tr + 2.0 * a * d)


@dataclass(frozen=True)
class OcclusionSpeedLimitSettings:
    """Parameters of the occlusion speed-limit rule."""

    decel_mps2: float = 4.0
    """Braking deceleration the rule assumes, a positive number [m/s^2]."""
    reaction_time_s: float = 0.5
    """Delay from a pedestrian becoming visible to braking [s]."""
    creep_speed_mps: float = 2.0
    """Floor of the limit, so the ego still creeps past the occlusion [m/s]."""
    emergence_margin_m: float = 1.0
    """How far ahead of the hazard's front end a pedestrian may step out [m]."""
    lookback_m: float = 0.0
    """The rule holds from this far behind the hazard's rear end; 0 = from anywhere before it [m]."""
    knot_spacing_m: float = 2.0
    """Spacing of the envelope's knots along the road [m]."""
    walking_speed_mps: float = 0.0
    """Speed assumed for a hidden pedestrian walking into the path; 0 = no credit [m/s]."""
    clearing_length_m: float = 5.5
    """Distance the front bumper travels past the conflict point before the body has cleared
    the pedestrian (body length, pedestrian diameter, a margin) [m]."""

    def __post_init__(self) -> None:
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")
        require_range("reaction_time_s", self.reaction_time_s, 0.0, 5.0, low_inclusive=True, unit="s")
        require_range("creep_speed_mps", self.creep_speed_mps, 0.0, 10.0, low_inclusive=True, unit="m/s")
        require_range("emergence_margin_m", self.emergence_margin_m, 0.0, 20.0, low_inclusive=True,
                      unit="m")
        require_range("lookback_m", self.lookback_m, 0.0, 1e4, low_inclusive=True, unit="m")
        require_range("knot_spacing_m", self.knot_spacing_m, 0.0, 50.0, unit="m")
        require_range("walking_speed_mps", self.walking_speed_mps, 0.0, 10.0, low_inclusive=True,
                      unit="m/s")
        require_range("clearing_length_m", self.clearing_length_m, 0.0, 50.0, low_inclusive=True,
                      unit="m")


class OcclusionSpeedLimitGenerator:
    """Speed bound along the road from every occluding hazard ahead (see the module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle (the envelope's reference) to front bumper of the ego [m].
    settings
        The rule's parameters.
    half_width_m
        Half the ego's width [m]: the body's side that must see past the occluder.
    """

    name = "occlusion-speed-limit"

    def __init__(self, body_front_m: float, settings: OcclusionSpeedLimitSettings | None = None,
                 half_width_m: float = 0.925) -> None:
        self.body_front_m = require_range("body_front_m", body_front_m, 0.0, 30.0, unit="m")
        self.half_width_m = require_range("half_width_m", half_width_m, 0.0, 5.0, unit="m")
        self.settings = settings if settings is not None else OcclusionSpeedLimitSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The speed bound over the context's horizon from the perceived hazards (None if none).

        ``context.extras["all_hazards"]`` when given, else ``context.hazards``.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        front = context.ego_s_m + self.body_front_m
        margin = self.settings.emergence_margin_m
        # Any hazard can hide someone; extras holds what the planner puts there (Planner.context).
        hazards = context.all_hazards
        spans = [(h.s_m - 0.5 * h.length_m, h.s_m + 0.5 * h.length_m, self._lateral_gap(h, context.ego_d_m))
                 for h in hazards if h.s_m + 0.5 * h.length_m + margin > front]
        if not spans:
            return None
        return self.envelope(context.ego_s_m, context.s_end_m, spans)

    def _lateral_gap(self, hazard: object, ego_d_m: float) -> float:
        """Lateral walk from the hazard's lane-side flank to the body's near side [m]."""
        d, width = float(hazard.d_m), float(hazard.width_m)  # type: ignore[attr-defined]
        if d < ego_d_m:  # a hazard on the right: the pedestrian walks left
            return max(ego_d_m - self.half_width_m - (d + 0.5 * width), 0.0)
        return max((d - 0.5 * width) - (ego_d_m + self.half_width_m), 0.0)

    def envelope(self, s_start_m: float, s_end_m: float,
                 hazards: Sequence[tuple[float, float] | tuple[float, float, float]]) -> Envelope:
        """The speed bound between two road positions.

        Parameters
        ----------
        s_start_m, s_end_m
            Road span to cover (rear-axle positions) [m].
        hazards
            ``(rear_s_m, front_s_m)`` of every occluding hazard, optionally with the lateral
            walk ``gap_m`` a pedestrian needs from its flank to the ego's path (used with
            ``walking_speed_mps > 0``; without it no walking credit is given) [m].
        """
        st = self.settings
        n = max(2, int(np.ceil((s_end_m - s_start_m) / st.knot_spacing_m)) + 1)
        s_end = max(s_end_m, s_start_m + 1e-3)
        s = even_knots(s_start_m, s_end, n)
        # Knots on both sides of each release point, so interpolation never lifts the limit early.
        release = np.array([h[1] + st.emergence_margin_m - self.body_front_m for h in hazards])
        extra = np.concatenate([release - 1e-3, release])
        s = sorted_unique(np.concatenate([s, extra[(extra > s_start_m) & (extra < s_end)]]))
        n = s.size
        limit = np.full(n, np.inf)
        front = s + self.body_front_m
        for hazard in hazards:
            rear_s, front_s = hazard[0], hazard[1]
            conflict = front_s + st.emergence_margin_m
            active = front < conflict
            if st.lookback_m > 0.0:
                active &= front > rear_s - st.lookback_m
            visible = conflict - front
            v = np.maximum(stopping_speed_limit_mps(visible, st.decel_mps2, st.reaction_time_s),
                           st.creep_speed_mps)
            if st.walking_speed_mps > 0.0 and len(hazard) > 2 and hazard[2] > 0.0:  # type: ignore[misc]
                walk_s = hazard[2] / st.walking_speed_mps  # type: ignore[misc]
                v = np.maximum(v, (np.maximum(visible, 0.0) + st.clearing_length_m) / walk_s)
            limit = np.where(active, np.minimum(limit, v), limit)
        inf = np.full(n, np.inf)
        return Envelope(s_m=s, lateral_lower_m=-inf, lateral_upper_m=inf, speed_lower_mps=np.zeros(n),
                        speed_upper_mps=limit, source=self.name)
