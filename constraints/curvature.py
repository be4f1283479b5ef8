"""A lateral-acceleration limit as a speed bound from the road's curvature: ``v <= sqrt(a_lat / |kappa|)``.

The kinematic bicycle tracks any curve at any speed; a real car (and its passengers) does not.
On the road's curved pieces the centripetal acceleration ``v^2 |kappa|`` stays within
``lateral_accel_mps2``. The curvature is sampled every ``step_m`` over the horizon, and each
knot takes the largest ``|kappa|`` within one step on either side, so that the bound, linear
between knots, already holds where a curve begins between two knots. A straight road (or a
context without a road) is not restricted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from constraints._arrays import sorted_unique
from constraints.context import ConstraintContext
from constraints.envelope import Envelope
from preempt_base.validation import require_range

__all__ = ["LateralAccelerationGenerator", "LateralAccelerationSettings"]


@dataclass(frozen=True)
class LateralAccelerationSettings:
    """Parameters of :class:`LateralAccelerationGenerator`."""

    lateral_accel_mps2: float = 3.0
    """Largest centripetal acceleration along the road [m/s^2] (a comfortable road car's)."""
    step_m: float = 1.0
    """Spacing of the curvature samples [m]."""

    def __post_init__(self) -> None:
        require_range("lateral_accel_mps2", self.lateral_accel_mps2, 0.0, 20.0, unit="m/s^2")
        require_range("step_m", self.step_m, 0.0, 50.0, unit="m")


class LateralAccelerationGenerator:
    """Speed bound from the road's curvature (module docstring).

    Parameters
    ----------
    settings
        The lateral-acceleration limit and sampling; the defaults when None.
    """

    name = "lateral-acceleration"
    hard = False

    def __init__(self, settings: LateralAccelerationSettings | None = None) -> None:
        self.settings = settings if settings is not None else LateralAccelerationSettings()

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The bound over the horizon, or None on a straight road.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        road = context.road
        path = getattr(road, "reference_path", None)
        if path is None or path.is_straight:
            return None
        st = self.settings
        s = sorted_unique(np.append(np.arange(context.ego_s_m, context.s_end_m, st.step_m), context.s_end_m))
        kappa = np.abs(np.asarray(path.curvature(s), dtype=float))
        # Each knot takes the largest curvature of its neighbours: the curve's start lies between two.
        widened = kappa.copy()
        np.maximum(widened[1:], kappa[:-1], out=widened[1:])
        np.maximum(widened[:-1], kappa[1:], out=widened[:-1])
        if not widened.any():
            return None
        with np.errstate(divide="ignore"):
            speed = np.sqrt(st.lateral_accel_mps2 / widened)
        bounds = np.empty((4, s.size))
        bounds[0], bounds[1], bounds[2], bounds[3] = -np.inf, np.inf, 0.0, speed
        return Envelope._from_rows(s, bounds, self.name, knots_checked=True)
