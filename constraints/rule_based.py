"""Rule-based occlusion speed limit: be able to stop within the distance you can see.

A parked hazard on the ego's side can hide a pedestrian who steps out just ahead of its front
end. Until the ego's front bumper has passed that point, the *visible distance* ``d`` is the
road length from the front bumper to it; the rule caps the speed so that the ego, reacting
after ``t_r`` and then braking at ``a``, stops within ``d``:

    v_max(d) = -a t_r + sqrt(a^2 t_r^2 + 2 a d)

(from ``v t_r + v^2 / (2 a) = d``), floored at a small creep speed so the ego still passes the
hazard (at the creep speed the stopping distance is a few decimetres). This is the classic
conservative baseline; it knows nothing about how people actually drive past hazards.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from common.validation import require_range
from constraints.aggregator import ConstraintContext
from constraints.envelope import Envelope

__all__ = ["OcclusionSpeedLimitGenerator", "OcclusionSpeedLimitSettings", "stopping_speed_limit_mps"]


def stopping_speed_limit_mps(visible_distance_m: np.ndarray | float, decel_mps2: float,
                             reaction_time_s: float) -> np.ndarray:
    """Largest speed from which the ego stops within the visible distance [m/s].

    ``v = -a t_r + sqrt(a^2 t_r^2 + 2 a d)``; negative distances count as zero.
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

    def __post_init__(self) -> None:
        require_range("decel_mps2", self.decel_mps2, 0.0, 30.0, unit="m/s^2")
        require_range("reaction_time_s", self.reaction_time_s, 0.0, 5.0, low_inclusive=True, unit="s")
        require_range("creep_speed_mps", self.creep_speed_mps, 0.0, 10.0, low_inclusive=True, unit="m/s")
        require_range("emergence_margin_m", self.emergence_margin_m, 0.0, 20.0, low_inclusive=True,
                      unit="m")
        require_range("lookback_m", self.lookback_m, 0.0, 1e4, low_inclusive=True, unit="m")
        require_range("knot_spacing_m", self.knot_spacing_m, 0.0, 50.0, unit="m")


class OcclusionSpeedLimitGenerator:
    """Speed bound along the road from every occluding hazard ahead (see the module docstring).

    Parameters
    ----------
    body_front_m
        Rear axle (the envelope's reference) to front bumper of the ego [m].
    settings
        The rule's parameters.
    """

    name = "occlusion-speed-limit"

    def __init__(self, body_front_m: float, settings: OcclusionSpeedLimitSettings | None = None) -> None:
        self.body_front_m = require_range("body_front_m", body_front_m, 0.0, 30.0, unit="m")
        self.settings = settings if settings is not None else OcclusionSpeedLimitSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The speed bound over the context's horizon from the perceived hazards (None if none).

        ``context.extras["all_hazards"]`` when given, else ``context.hazards``.
        """
        front = context.ego_s_m + self.body_front_m
        margin = self.settings.emergence_margin_m
        hazards = context.extras.get("all_hazards", context.hazards)  # any hazard can hide someone
        spans = [(h.s_m - 0.5 * h.length_m, h.s_m + 0.5 * h.length_m) for h in hazards
                 if h.s_m + 0.5 * h.length_m + margin > front]
        if not spans:
            return None
        return self.envelope(context.ego_s_m, context.s_end_m, spans)

    def envelope(self, s_start_m: float, s_end_m: float,
                 hazards: Sequence[tuple[float, float]]) -> Envelope:
        """The speed bound between two road positions.

        Parameters
        ----------
        s_start_m, s_end_m
            Road span to cover (rear-axle positions) [m].
        hazards
            ``(rear_s_m, front_s_m)`` of every occluding hazard [m].
        """
        st = self.settings
        n = max(2, int(np.ceil((s_end_m - s_start_m) / st.knot_spacing_m)) + 1)
        s_end = max(s_end_m, s_start_m + 1e-3)
        s = np.linspace(s_start_m, s_end, n)
        # Knots on both sides of each release point, so interpolation never lifts the limit early.
        release = np.array([front_s + st.emergence_margin_m - self.body_front_m for _r, front_s in hazards])
        extra = np.concatenate([release - 1e-3, release])
        s = np.union1d(s, extra[(extra > s_start_m) & (extra < s_end)])
        n = s.size
        limit = np.full(n, np.inf)
        front = s + self.body_front_m
        for rear_s, front_s in hazards:
            conflict = front_s + st.emergence_margin_m
            active = front < conflict
            if st.lookback_m > 0.0:
                active &= front > rear_s - st.lookback_m
            v = np.maximum(stopping_speed_limit_mps(conflict - front, st.decel_mps2, st.reaction_time_s),
                           st.creep_speed_mps)
            limit = np.where(active, np.minimum(limit, v), limit)
        inf = np.full(n, np.inf)
        return Envelope(s_m=s, lateral_lower_m=-inf, lateral_upper_m=inf, speed_lower_mps=np.zeros(n),
                        speed_upper_mps=limit, source=self.name)
