"""A constraint generator's envelope kept between cycles while its inputs stay put.

A generator's envelope is a function of the cycle's :class:`constraints.ConstraintContext`:
the ego's road-frame pose and speed, the perceived hazards and road users, the road and the
horizon. :class:`CachedGenerator` answers from the last call when every input that is not the
ego's pose is the same (the same objects, or objects equal by value) and the ego's pose and
speed moved by at most :class:`GeneratorCacheSettings`' tolerances; any other change, or
:meth:`CachedGenerator.clear`, invalidates it.

The kept envelope is re-anchored to the new horizon: its first and last knots move to the new
ego position and horizon end (by at most the position tolerance plus the time horizon times the
speed tolerance), everything else stays. For the standard generators, whose bounds are
Lipschitz in the ego's pose (the learned envelope's widening near the ego moves with ``d``,
heading and speed; ramps have slopes below 1), that is within a few times the tolerances of a
fresh call: at the defaults within :data:`ENVELOPE_TOLERANCE` (tested against fresh calls in
``tests/planner/test_generator_cache.py``). A generator with a threshold (applies from some
distance on) may switch up to one tolerance later than a fresh call would.

The cache assumes that a generator's envelope is a function of the context: a generator that
reads anything else (state of its own, a clock, a topic) declares ``cacheable = False`` and is
asked every cycle. The standard generators keep no state between cycles (the learned one keeps
its per-hazard plans, which are functions of the hazards).

Where it pays: whenever a cycle's inputs repeat, which is every cycle while the ego stands
(waiting for a pedestrian, after an emergency stop) and whenever the planner runs faster than
perception and the ego moves less than the tolerance between cycles. A moving ego at 10 Hz moves
centimetres to metres a cycle, so there the cache misses and costs one comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from constraints import ConstraintContext, ConstraintGenerator, Envelope
from preempt_base.validation import require_range

__all__ = ["ENVELOPE_TOLERANCE", "CachedGenerator", "GeneratorCacheSettings"]

ENVELOPE_TOLERANCE = (0.005, 0.005)
"""How far a kept envelope may be from a fresh call's at the default tolerances: lateral [m],
speed [m/s], at any position of the horizon (the test's bound)."""


@dataclass(frozen=True)
class GeneratorCacheSettings:
    """How far the ego may move before a generator is asked again (see the module docstring)."""

    position_m: float = 1e-4
    """Largest change of the ego's along-road position [m]. Small, because the learned
    envelope's widening near the ego moves with it: a bound ``x`` from the ego's value and a
    widening over ``b`` metres change by up to ``x / b`` per metre the ego moves (16 m/s per
    metre found at a standstill in front of a truck)."""
    lateral_m: float = 1e-3
    """Largest change of the ego's lateral offset [m]."""
    heading_rad: float = 1e-4
    """Largest change of the ego's heading relative to the road [rad]."""
    speed_mps: float = 2e-5
    """Largest change of the ego's speed [m/s]. Small for the same reason as
    :attr:`position_m`: the distance horizon is speed times the time horizon, so a speed change
    moves every knot of an envelope that spans the horizon by up to ``horizon_s`` times it."""

    def __post_init__(self) -> None:
        require_range("position_m", self.position_m, 0.0, 1.0, low_inclusive=True, unit="m")
        require_range("lateral_m", self.lateral_m, 0.0, 1.0, low_inclusive=True, unit="m")
        require_range("heading_rad", self.heading_rad, 0.0, 0.1, low_inclusive=True, unit="rad")
        require_range("speed_mps", self.speed_mps, 0.0, 1.0, low_inclusive=True, unit="m/s")


def _same(a: object, b: object) -> bool:
    """The same object, or equal by value (frozen dataclasses and tuples of them)."""
    if a is b:
        return True
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # e.g. arrays, whose == is elementwise
        return False


class CachedGenerator:
    """A generator whose last envelope is kept while its inputs stay within a tolerance.

    It has the wrapped generator's ``name``, ``hard`` and ``provides_lateral_reference``, so the
    aggregator and the planner treat it as that generator.

    Parameters
    ----------
    generator
        The generator asked on a miss.
    settings
        The tolerances.
    """

    def __init__(self, generator: ConstraintGenerator, settings: GeneratorCacheSettings) -> None:
        self.inner = generator
        self.settings = settings
        self.name = generator.name
        self.hard = bool(getattr(generator, "hard", False))
        self.provides_lateral_reference = bool(getattr(generator, "provides_lateral_reference", False))
        self.hits = 0
        """Calls answered from the kept envelope."""
        self.misses = 0
        """Calls that asked the generator."""
        self._context: ConstraintContext | None = None
        self._envelope: Envelope | None = None

    def clear(self) -> None:
        """Forget the kept envelope (a new episode, another road)."""
        self._context = None
        self._envelope = None

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The generator's envelope for ``context``, from the last call when it still holds.

        Parameters
        ----------
        context
            This cycle's inputs.

        Returns
        -------
        Envelope or None
            The envelope (None where the generator does not apply).
        """
        last = self._context
        if last is not None and self._holds(last, context):
            movable, kept = self._reanchored(self._envelope, last, context)
            if movable:
                self.hits += 1
                return kept
        self.misses += 1
        envelope = self.inner.generate(context)
        self._context, self._envelope = context, envelope
        return envelope

    def _holds(self, last: ConstraintContext, now: ConstraintContext) -> bool:
        """True when ``now`` differs from ``last`` only by an ego move within the tolerances."""
        tol = self.settings
        if not (abs(now.ego_s_m - last.ego_s_m) <= tol.position_m
                and abs(now.ego_d_m - last.ego_d_m) <= tol.lateral_m
                and abs(now.ego_heading_rad - last.ego_heading_rad) <= tol.heading_rad
                and abs(now.ego_speed_mps - last.ego_speed_mps) <= tol.speed_mps):
            return False
        if (now.road is not last.road or now.horizon_s != last.horizon_s
                or now.min_horizon_m != last.min_horizon_m or not _same(now.layout, last.layout)
                or not _same(now.hazards, last.hazards)):
            return False
        extras, before = now.extras, last.extras
        if extras is before:
            return True
        return extras.keys() == before.keys() and all(_same(extras[k], before[k]) for k in extras)

    @staticmethod
    def _reanchored(envelope: Envelope | None, last: ConstraintContext, now: ConstraintContext
                    ) -> tuple[bool, Envelope | None]:
        """Whether ``envelope`` can be moved to ``now``'s horizon, and the moved envelope.

        An envelope whose end knots are the last context's horizon gets ``now``'s ends (when
        they keep the knots strictly increasing); one with other ends is kept as it is only when
        the horizon did not move at all (its knots may follow the ego in another way).
        """
        if envelope is None:
            return True, None
        start, end = now.ego_s_m, now.s_end_m
        knots = envelope.s_m
        if start == last.ego_s_m and end == last.s_end_m:
            return True, envelope
        if knots.size < 2 or knots[0] != last.ego_s_m or knots[-1] != last.s_end_m:
            return False, None
        inner_first = knots[1] if knots.size > 2 else end
        inner_last = knots[-2] if knots.size > 2 else start
        if not (start < inner_first and end > inner_last and math.isfinite(end)):
            return False, None
        moved = envelope.s_m.copy()
        moved[0], moved[-1] = start, end
        return True, replace(envelope, s_m=moved)
