"""The three-tier stack in one object: perception input -> constraint generators -> aggregator -> MPC.

:class:`Planner` is what a user embeds. Each :meth:`Planner.plan` call

1. converts the Cartesian ego state into the road frame of the current route segment
   (:class:`scenarios.Road`),
2. turns the perceived objects into a :class:`constraints.ConstraintContext`: the hazards
   next to the ego's lane as ``hazards`` (a van parked across the oncoming lane shapes no
   pre-emptive behaviour), every hazard and standing obstacle in ``extras["all_hazards"]``,
   visible pedestrians in ``extras["pedestrians"]``, oncoming cars in ``extras["oncoming"]`` and
   every road user that is not a standing obstacle in ``extras["road_users"]`` (one table,
   :data:`_BUCKETS`, by the kind's mobility and what the object does),
3. asks every generator for its envelope and lets the :class:`constraints.ConstraintAggregator`
   intersect and repair them,
4. solves the MPC through the aggregated envelope, tracking the speed limit and, laterally,
   the centre of the *reference generator*'s corridor where it applies
   (:meth:`constraints.Envelope.centre_at`; the learned envelope by default: it is the
   demonstrated path) and the lane centre elsewhere,

and returns a :class:`PlannerResult` with every intermediate result and the cycle's timings.
Generators are pluggable: pass any objects that follow the :class:`constraints.ConstraintGenerator`
protocol.
"""

from __future__ import annotations

import functools
import logging
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, cast

import numpy as np

from constraints import (
    ConstraintAggregator,
    ConstraintContext,
    ConstraintGenerator,
    Envelope,
    PerceivedObject,
    RoadLayout,
    relevant_hazards,
)
from constraints.obstacles import lane_free_width_m
from constraints.road_users import RoadUserTrack, road_user_from_object
from planner.generator_cache import CachedGenerator, GeneratorCacheSettings
from planner.mpc import MpcController, MpcSettings, Plan, SolverStatus
from preempt_base import InvalidInputError
from preempt_base.validation import require_finite_array, require_range
from scenarios import Hazard, Road
from scenarios.road_users import Mobility, RoadUserKindInfo, road_user_kind
from vehicle import VehicleParams

__all__ = ["EGO_RANGES", "LANE_CENTRE", "OBJECT_FIELDS", "OBJECT_RANGES", "STEER_MARGIN_RAD", "Planner",
           "PlannerResult", "PlannerSettings", "check_object_ranges", "validate_objects"]

_LOG = logging.getLogger(__name__)

OBJECT_FIELDS: dict[str, tuple[str, ...]] = {
    "pedestrian": ("s_m", "d_m", "vd_mps"),
    "default": ("s_m", "d_m", "length_m", "width_m"),
}
"""The numeric attributes a perceived object must have (finite numbers): a pedestrian its position,
its speed across the road and ``width_m`` or ``radius_m``; every other kind (``"default"``) its
position and footprint. ``vs_mps``, ``vd_mps`` and ``heading_rad`` are optional otherwise (0 when
absent), and must then be finite numbers too."""

_OPTIONAL_FIELDS = ("vs_mps", "vd_mps", "heading_rad")


def validate_objects(perceived_objects: object) -> tuple[PerceivedObject, ...]:
    """The perceived objects, checked at the planner's boundary.

    Every object needs a ``kind`` (any name: one that ``scenarios.ROAD_USER_KINDS`` does not list
    is an ``"unknown"`` obstacle with its footprint) and the attributes of :data:`OBJECT_FIELDS`
    as finite numbers. Garbage (``None``, a number, a dict, a pedestrian without its speed)
    raises the project's error here, naming the object's index and what is missing, instead of
    an ``AttributeError`` deep inside a generator.

    Raises
    ------
    InvalidInputError
        ``perceived_objects`` is not a sequence, or an object is malformed.
    """
    if isinstance(perceived_objects, str | bytes | dict) or not isinstance(perceived_objects, Sequence):
        raise InvalidInputError(f"perceived_objects must be a sequence of objects, got "
                                f"{type(perceived_objects).__name__}")
    for index, obj in enumerate(perceived_objects):
        if not hasattr(obj, "kind") or isinstance(obj, str | bytes | dict):
            raise InvalidInputError(f"perceived_objects[{index}]: a {type(obj).__name__} without 'kind'; "
                                    "each object needs a kind (a name of scenarios.ROAD_USER_KINDS), "
                                    "s_m, d_m and its footprint (e.g. scenarios.ObservedObject)")
        kind = road_user_kind(obj.kind).name
        needed = OBJECT_FIELDS.get(kind, OBJECT_FIELDS["default"])
        if kind == "pedestrian":
            needed = (*needed, "radius_m" if hasattr(obj, "radius_m") else "width_m")
        parked = getattr(obj, "parked", None)
        if (parked is None or type(parked) is bool) and _plainly_valid(obj, _field_checks(needed)):
            continue
        _check_object(index, kind, obj, needed)
    # Each one now has a kind and the numbers its kind needs (the checks above).
    return cast("tuple[PerceivedObject, ...]", tuple(perceived_objects))


_FieldCheck = tuple[str, bool, float, float, bool]
"""A field's name, whether it is required, its range (low, high) and whether low is excluded."""


@functools.cache
def _field_checks(needed: tuple[str, ...]) -> tuple[_FieldCheck, ...]:
    """Every field :func:`validate_objects` reads of an object that needs ``needed``, with its range.

    A field without a range gets the largest finite floats as one: finite is what is asked of it.
    """
    checks = []
    for name in dict.fromkeys((*needed, *_OPTIONAL_FIELDS, *OBJECT_RANGES)):
        low, high, _ = OBJECT_RANGES.get(name, (-sys.float_info.max, sys.float_info.max, ""))
        checks.append((name, name in needed, low, high, name in _SIZES))
    return tuple(checks)


def _plainly_valid(obj: object, checks: tuple[_FieldCheck, ...]) -> bool:
    """True when every field of ``checks`` is a float in its range, or absent where allowed.

    The usual object (a perception stack's floats). Such an object passes every check of
    :func:`_check_object` (a NaN or an infinity is outside every range); anything else goes
    through those, which say what is wrong, or accept what is only unusual (an integer, a
    NumPy number). One pass over the fields instead of the checks' two.
    """
    for name, required, low, high, open_low in checks:
        value = getattr(obj, name, None)
        if type(value) is float:
            if (low < value if open_low else low <= value) and value <= high:
                continue
            return False
        if value is None and not required:
            continue
        return False
    return True


def _check_object(index: int, kind: str, obj: object, needed: tuple[str, ...]) -> None:
    """The checks of :func:`validate_objects` for one object, with their messages."""
    raw_kind = getattr(obj, "kind", None)
    label = raw_kind if isinstance(raw_kind, str) else repr(raw_kind)
    for name in (*needed, *_OPTIONAL_FIELDS):
        value = getattr(obj, name, None)
        if type(value) is float and value - value == 0.0:
            continue  # a finite float (inf - inf and NaN - NaN are NaN)
        if value is None and name not in needed:
            continue  # an optional field left out
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
            raise InvalidInputError(f"perceived_objects[{index}] ({label}): {name} must be a number, "
                                    f"got {'nothing' if value is None else repr(value)}")
        if not math.isfinite(float(value)):
            raise InvalidInputError(f"perceived_objects[{index}] ({label}): {name} must be finite, "
                                    f"got {value!r}")
    parked = getattr(obj, "parked", None)
    if parked is not None and not isinstance(parked, bool | np.bool_):
        raise InvalidInputError(f"perceived_objects[{index}] ({label}): parked must be True or False "
                                f"when given, got {parked!r}")
    check_object_ranges(index, kind, obj)


OBJECT_RANGES: dict[str, tuple[float, float, str]] = {
    "s_m": (-1e6, 1e6, "m"),
    "d_m": (-1e3, 1e3, "m"),
    "length_m": (0.0, 1e3, "m"),
    "width_m": (0.0, 100.0, "m"),
    "radius_m": (0.0, 2.0, "m"),
    "vs_mps": (-70.0, 70.0, "m/s"),
    "vd_mps": (-70.0, 70.0, "m/s"),
}
"""Range of each numeric attribute of a perceived object, whatever its kind: (low, high, unit),
closed at both ends except that a size (length, width, radius) must be positive. Positions are
in the road frame (``s`` along the reference path, ``d`` left of it); sizes reach from a
pedestrian (radius up to 2 m) to a standing obstacle as perception may report it, a wall or a
road boundary up to 1 km long (the planner keeps only its part near the road, in pieces of a
hazard's size); speeds are along (``vs``) and across (``vd``) the road, either up to 70 m/s
(a car crossing at a junction moves across the road at its whole speed)."""

_SIZES = frozenset({"length_m", "width_m", "radius_m"})


def check_object_ranges(index: int, kind: str, obj: object) -> None:
    """Check the attributes of :data:`OBJECT_RANGES` that a perceived object has.

    By attribute, not by kind: every kind's positions, sizes and speeds share one range.

    Raises
    ------
    InvalidInputError
        An attribute outside its range; the message names the object, the attribute, the value
        and the range.
    """
    for name, (low, high, unit) in OBJECT_RANGES.items():
        value = getattr(obj, name, None)
        if value is None or isinstance(value, bool) or not isinstance(value, int | float | np.number):
            continue  # absent, or not a number: validate_objects says so for the fields it needs
        value = float(value)
        if not (low < value if name in _SIZES else low <= value) or not value <= high:
            opening = "(" if name in _SIZES else "["
            raise InvalidInputError(f"perceived_objects[{index}] ({kind}): {name} must lie in "
                                    f"{opening}{low:g}, {high:g}] {unit}, got {value:g} {unit}")


EGO_RANGES: dict[str, tuple[float, float, str]] = {
    "x": (-1e7, 1e7, "m"),
    "y": (-1e7, 1e7, "m"),
    "heading": (-1e3, 1e3, "rad"),
    "speed": (-0.5, 70.0, "m/s"),
}
"""Range of each entry of the Cartesian ego state (x, y, heading, speed), closed at both
ends; the steering angle's range is the vehicle's own, see :meth:`Planner.plan`. Positions
are world coordinates of the rear axle (10 000 km either way, as a CommonRoad file's); the
heading need not be wrapped (it is, here), 1000 rad is about 160 turns; the planner drives
forwards only: a reverse speed is refused, and the 0.5 m/s below zero it accepts is a
standstill's sensor noise (planned as the speed it is)."""

STEER_MARGIN_RAD = 0.05
"""How far past the vehicle's steering limit a measured steering angle is still accepted [rad]
(sensor noise; the plant never steers past the limit)."""

_STOPPED = frozenset({SolverStatus.OFF_ROAD, SolverStatus.OFF_CORRIDOR})
"""Statuses of the plans that brake instead of solving (see :attr:`PlannerResult.degraded`)."""


class _Bucket(Enum):
    """Where a perceived object goes in the generators' context."""

    HAZARD = "hazard"
    """A standing vehicle that may hide someone: a ``scenarios.Hazard`` (``all_hazards``, and
    ``hazards`` when beside the ego lane)."""
    OBSTACLE = "obstacle"
    """Another standing obstacle: a ``scenarios.Hazard`` in ``all_hazards`` only (its footprint)."""
    PEDESTRIAN = "pedestrian"
    """``pedestrians`` and ``road_users``."""
    ONCOMING = "oncoming"
    """``oncoming`` and ``road_users``."""
    ROAD_USER = "road-user"
    """``road_users``."""


class _Motion(Enum):
    """What a perceived object is doing, as far as the context's buckets care."""

    PARKED = "parked"
    """The source says it never moves."""
    STILL = "still"
    """Standing now (slower than ``_STILL_MPS``)."""
    ALONG = "along"
    """Moving, not against the road's direction."""
    AGAINST = "against"
    """Moving against the road's direction (faster than ``_STILL_MPS`` towards the ego)."""


_STILL_MPS = 0.2
"""Speed under which a perceived object counts as standing [m/s] (estimation noise of a parked car)."""

_BUCKETS: dict[tuple[Mobility, _Motion], _Bucket | None] = {
    # None: a standing obstacle, a hazard when its kind may hide a pedestrian.
    (Mobility.STATIC, _Motion.PARKED): None,
    (Mobility.STATIC, _Motion.STILL): None,
    (Mobility.STATIC, _Motion.ALONG): _Bucket.ROAD_USER,  # an "unknown" that moves
    (Mobility.STATIC, _Motion.AGAINST): _Bucket.ROAD_USER,
    (Mobility.VEHICLE, _Motion.PARKED): None,
    (Mobility.VEHICLE, _Motion.STILL): _Bucket.ROAD_USER,  # stopped in traffic: followed or passed
    (Mobility.VEHICLE, _Motion.ALONG): _Bucket.ROAD_USER,
    (Mobility.VEHICLE, _Motion.AGAINST): _Bucket.ONCOMING,
    (Mobility.VULNERABLE, _Motion.PARKED): None,
    (Mobility.VULNERABLE, _Motion.STILL): _Bucket.ROAD_USER,
    (Mobility.VULNERABLE, _Motion.ALONG): _Bucket.ROAD_USER,
    (Mobility.VULNERABLE, _Motion.AGAINST): _Bucket.ROAD_USER,
}
"""Context bucket by mobility and motion, for kinds without a study role."""

_ROLE_BUCKETS = {"hazard": _Bucket.HAZARD, "pedestrian": _Bucket.PEDESTRIAN, "oncoming": _Bucket.ONCOMING}
"""The study's roles and the pedestrian go where they always went, whatever they do."""


def _bucket(obj: Any, info: RoadUserKindInfo) -> _Bucket:
    """The context bucket of one validated perceived object of kind ``info`` (see :data:`_BUCKETS`)."""
    role = _ROLE_BUCKETS.get(info.name)
    if role is not None:
        return role
    vs = float(getattr(obj, "vs_mps", 0.0) or 0.0)
    vd = float(getattr(obj, "vd_mps", 0.0) or 0.0)
    if bool(getattr(obj, "parked", False)) or info.name == "parkedVehicle":
        motion = _Motion.PARKED
    elif math.hypot(vs, vd) < _STILL_MPS:
        motion = _Motion.STILL
    else:
        motion = _Motion.AGAINST if vs < -_STILL_MPS else _Motion.ALONG
    bucket = _BUCKETS[(info.mobility, motion)]
    if bucket is None:
        return _Bucket.HAZARD if info.may_hide_pedestrian else _Bucket.OBSTACLE
    return bucket


_IN_LANE_MARGIN_M = 0.3
"""Clearance from a hazard's flank when judging whether it leaves the body room in the lane [m]
(``constraints.StaticObstacleSettings.lateral_margin_m``'s default)."""

_OBSTACLE_PIECE_M = 30.0
"""Longest piece a standing obstacle is cut into along the road (``scenarios.Hazard``'s limit) [m]."""
_OBSTACLE_REACH_M = 5.0
"""How far beyond the road's edges a standing obstacle is kept laterally (nothing the body does
reaches further; ``scenarios.Hazard`` takes offsets up to 50 m and widths up to 10 m) [m]."""


_OBSERVED_HAZARDS_KEPT = 64
"""Perceived hazards a planner keeps as :class:`scenarios.Hazard` objects (forgotten all at once
beyond this, and when the road changes)."""

LANE_CENTRE = "lane-centre"
"""``PlannerSettings.reference_generator`` value that tracks the lane centre whatever the generators."""


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of :class:`Planner`."""

    mpc: MpcSettings = field(default_factory=MpcSettings.realtime)
    """Low-level settings: :meth:`planner.mpc.MpcSettings.realtime`, the preset chosen on the
    closed loop (``MpcSettings()`` alone is the plain, exact-by-default controller)."""
    horizon_s: float = 5.0
    """Time horizon of the constraint generators [s]."""
    min_horizon_m: float = 30.0
    """Shortest distance horizon of the constraint generators [m]."""
    reference_generator: str | None = None
    """Name of the generator whose corridor centre is the lateral reference where it applies.
    None chooses by type: the first generator that declares ``provides_lateral_reference = True``
    (:class:`constraints.LearnedHazardGenerator` does), or the lane centre when there is none;
    :data:`LANE_CENTRE` always tracks the lane centre. A name that matches no generator raises
    :class:`~preempt_base.InvalidInputError` when the :class:`Planner` is built."""
    speed_reference_mps: float | None = None
    """Speed to track [m/s]; None tracks the road's speed limit."""
    hazard_relevance_m: float = 1.0
    """Hazards whose lane-side flank lies within this distance of the ego's lane are handed to
    the generators as ``context.hazards`` (the paper's hazards next to the driving lane); all
    perceived hazards are in ``context.extras["all_hazards"]`` [m]."""
    body_corridor_margin_m: float = 0.2
    """The aggregator's narrowest corridor is the body's width plus this [m] (room for a heading
    error): soft generators never narrow a hard corridor below it
    (:class:`constraints.ConstraintAggregator` ``min_corridor_m``)."""

    generator_cache: GeneratorCacheSettings | None = field(default_factory=GeneratorCacheSettings)
    """How far the ego may move before a generator is asked again: each generator's envelope is
    kept while every other input of the cycle stays the same (:mod:`planner.generator_cache`);
    None asks every generator every cycle."""

    max_off_road_m: float = 5.0
    """Farthest the ego's rear axle may be outside its road's frame -- beyond the road's edges
    laterally, before the reference path's start or past its end -- for a plan [m]. Beyond it
    (a localisation jump, the wrong road handed to :meth:`Planner.set_road`) the planner solves
    nothing: the plan brakes with the steering held, its status is ``off-road`` with the
    distance in its ``detail``, and the result is :attr:`PlannerResult.degraded`."""

    def __post_init__(self) -> None:
        if not isinstance(self.mpc, MpcSettings):
            raise InvalidInputError(f"mpc must be MpcSettings, got {type(self.mpc).__name__}")
        if self.generator_cache is not None and not isinstance(self.generator_cache, GeneratorCacheSettings):
            raise InvalidInputError("generator_cache must be GeneratorCacheSettings or None, got "
                                    f"{type(self.generator_cache).__name__}")
        require_range("horizon_s", self.horizon_s, 0.0, 60.0, unit="s")
        require_range("min_horizon_m", self.min_horizon_m, 0.0, 1e3, unit="m")
        require_range("hazard_relevance_m", self.hazard_relevance_m, 0.0, 20.0, low_inclusive=True, unit="m")
        require_range("max_off_road_m", self.max_off_road_m, 0.0, 1e3, unit="m")
        require_range("body_corridor_margin_m", self.body_corridor_margin_m, 0.0, 2.0, low_inclusive=True,
                      unit="m")
        if self.speed_reference_mps is not None:
            require_range("speed_reference_mps", self.speed_reference_mps, 0.0, 70.0, low_inclusive=True,
                          unit="m/s")


@dataclass(frozen=True)
class PlannerResult:
    """One planning cycle with every intermediate result."""

    plan: Plan
    """The MPC's plan (states, inputs, slack, status, solver diagnostics)."""
    envelopes: dict[str, Envelope | None]
    """What each generator returned this cycle (None: it did not apply)."""
    aggregate: Envelope
    """The aggregated, repaired envelope handed to the MPC."""
    context: ConstraintContext
    """The generators' input."""
    frenet_state: np.ndarray
    """Ego state in the road frame (s, d, heading error, speed, steer)."""
    lateral_reference_m: np.ndarray
    """Lateral reference per MPC knot [m]."""
    timings_s: dict[str, float]
    """Wall time of ``perception``, ``generators`` (with aggregation), ``mpc`` and ``total`` [s]."""
    failed_generators: dict[str, str] = field(default_factory=dict)
    """Generators that raised this cycle (name -> error): their envelopes were dropped and the
    rest of the stack planned without them."""
    cycle: int = 0
    """Number of this cycle among the planner's cycles since it was built (0, 1, ...): the order
    in which cycles called from several threads ran (see :class:`Planner`)."""

    @property
    def degraded(self) -> bool:
        """True when a generator failed, or the ego was off its road or corridor.

        See :attr:`failed_generators`; off the road or corridor, the status is ``off-road`` or
        ``off-corridor`` and the plan brakes.
        """
        return bool(self.failed_generators) or self.plan.status in _STOPPED

    @property
    def first_input(self) -> np.ndarray:
        """The command to apply now: acceleration [m/s^2], steering rate [rad/s]."""
        return self.plan.first_input

    @property
    def fallback(self) -> bool:
        """True when the MPC returned its fallback plan."""
        return self.plan.fallback

    @property
    def status(self) -> str:
        """The MPC's status."""
        return self.plan.status

    def bounds_at(self, s_m: float) -> tuple[float, float, float]:
        """Aggregated (lateral lower, lateral upper, speed upper) at ``s_m``.

        Parameters
        ----------
        s_m
            Position along the road [m].
        """
        lo, hi, _vlo, vhi = self.aggregate.at(s_m)
        return float(lo[0]), float(hi[0]), float(vhi[0])


class _TracedGenerator:
    """Wraps a generator so the planner can report what it returned this cycle (the cycle's trace).

    And isolates its failures: a generator that raises is logged, its failure kept in the trace and it is
    treated as not applying, so one faulty generator cannot take the whole planner (and the car's plan) down.
    """

    def __init__(self, generator: ConstraintGenerator, cache: GeneratorCacheSettings | None = None) -> None:
        self.inner = generator
        # What is asked each cycle: the generator, or its envelope kept while the inputs stay put.
        # A generator that reads more than the context (its own state, a clock) says
        # ``cacheable = False``.
        self.source: ConstraintGenerator | CachedGenerator = generator
        if cache is not None and getattr(generator, "cacheable", True):
            self.source = CachedGenerator(generator, cache)
        self.name = generator.name
        self.hard = bool(getattr(generator, "hard", False))
        self.last: Envelope | None = None
        self.failure: str | None = None

    def generate(self, context: ConstraintContext) -> Envelope | None:
        self.failure = None
        try:
            self.last = self.source.generate(context)
        except Exception as error:
            self.last = None
            self.failure = f"{type(error).__name__}: {error}"
            _LOG.warning("constraint generator %r failed at s = %.1f m and was left out of this "
                         "cycle: %s", self.name, context.ego_s_m, self.failure)
        return self.last


class Planner:
    """The embeddable three-tier planner (see the module docstring).

    Parameters
    ----------
    road
        The road (route segment) being driven: a :class:`scenarios.Road`.
    generators
        Constraint generators, asked in order (see :func:`benchmarks.policies.default_generators`).
    params
        The ego vehicle.
    settings
        Horizons, references and the MPC settings.
    controller
        An existing :class:`MpcController` to reuse (its compiled QP is kept); built if None.

    Notes
    -----
    **Threads.** One planner may be called from several threads (a ROS 2 multi-threaded
    executor does this): :meth:`plan`, :meth:`reset` and :meth:`set_road` hold the planner's
    lock, so cycles run one after the other, each exactly as it would from one thread in the
    same order (:attr:`PlannerResult.cycle` numbers them). A second caller waits for the cycle
    under way instead of failing: measured with ``preempt bench concurrency``, the uncontended
    lock costs well under a microsecond a cycle (see the embedding guide). Several
    planners in several threads run in parallel: each has its own controller, solver workspace
    and caches (the compiled CasADi functions they share are only read). Sharing one
    :class:`MpcController` between planners is safe too (it has its own lock) but serialises
    them, and their plans then depend on each other's warm starts.
    """

    def __init__(self, road: Road, generators: Sequence[ConstraintGenerator],
                 params: VehicleParams | None = None, settings: PlannerSettings | None = None,
                 controller: MpcController | None = None) -> None:
        # Held by every call that reads or changes the per-cycle state (the controller's warm
        # start, the hazard cache, the road): OSQP's workspace is not reentrant, and two
        # cycles interleaved corrupt its memory or silently mix their problems' data.
        self._lock = threading.Lock()
        self._cycle = 0
        self.params = params if params is not None else VehicleParams()
        self.settings = settings if settings is not None else PlannerSettings()
        self.controller = controller if controller is not None else MpcController(self.params,
                                                                                 self.settings.mpc)
        self._traced = [_TracedGenerator(g, self.settings.generator_cache) for g in generators]
        self.aggregator = ConstraintAggregator(
            self._traced, min_corridor_m=self.params.width_m + self.settings.body_corridor_margin_m)
        self.reference_generator = self._choose_reference(self.settings.reference_generator)
        self._clear_width_m = self.params.width_m + self.settings.body_corridor_margin_m + _IN_LANE_MARGIN_M
        self._set_road(road)

    def _choose_reference(self, requested: str | None) -> str | None:
        names = [r.name for r in self._traced]
        if requested == LANE_CENTRE:
            return None
        if requested is None:
            return next((r.name for r in self._traced
                         if getattr(r.inner, "provides_lateral_reference", False)), None)
        if requested not in names:
            raise InvalidInputError(f"reference_generator {requested!r} is not one of the planner's "
                                    f"generators {names}; use None to choose by type or {LANE_CENTRE!r}")
        return requested

    @property
    def generators(self) -> tuple[ConstraintGenerator, ...]:
        """The generators, in order."""
        return tuple(r.inner for r in self._traced)

    def set_road(self, road: Road) -> None:
        """Switch to another road (the next route segment) and forget the previous plan.

        Parameters
        ----------
        road
            The road of the next route segment.
        """
        with self._lock:
            self._set_road(road)

    def _set_road(self, road: Road) -> None:
        self.road = road
        self.layout = RoadLayout.from_road(road)
        # The hazards perception reported, as the stack's type (frozen, so one object serves every
        # cycle a parked hazard stays in view; the generators' own caches then match it at once).
        self._observed: dict[tuple[float, float, float, float, str], Hazard] = {}
        self._path = road.reference_path
        # A straight road hands the controller a number: no curvature look-up per knot and cycle.
        self._curvature: float | Callable[[np.ndarray], np.ndarray] = (
            0.0 if self._path.is_straight else self._path.curvature)
        self._clear_generator_caches()
        self.controller.reset()

    def _clear_generator_caches(self) -> None:
        """Forget every kept envelope (a new episode or road starts from fresh calls)."""
        for traced in self._traced:
            if isinstance(traced.source, CachedGenerator):
                traced.source.clear()

    def reset(self) -> None:
        """Forget the previous plan (new episode on the same road)."""
        with self._lock:
            self._clear_generator_caches()
            self.controller.reset()

    def to_frenet(self, ego_state: np.ndarray) -> np.ndarray:
        """Road-frame state (s, d, heading error, speed, steer) of a Cartesian ego state.

        Parameters
        ----------
        ego_state
            Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        """
        s_arr, d_arr = self._path.to_frenet(ego_state[0], ego_state[1])
        s = float(s_arr)
        err = (float(ego_state[2]) - float(self._path.heading(s)) + math.pi) % (2 * math.pi) - math.pi
        return np.array([s, float(d_arr), err, float(ego_state[3]), float(ego_state[4])])

    def context(self, frenet_state: np.ndarray, perceived_objects: Sequence[PerceivedObject]
                ) -> ConstraintContext:
        """The generators' input for a road-frame state and the perceived objects.

        Objects need a ``kind`` (a name of ``scenarios.ROAD_USER_KINDS``; any other name is an
        ``"unknown"`` obstacle), ``s_m``, ``d_m``, ``length_m``, ``width_m`` and, for pedestrians,
        ``vd_mps`` (e.g. ``scenarios.ObservedObject``); see :func:`validate_objects`.
        Standing vehicles that may hide someone (the study's ``"hazard"``, a ``parked`` vehicle)
        become ``scenarios.Hazard`` objects in ``extras["all_hazards"]`` and, beside the ego
        lane, ``hazards``; other standing obstacles only ``extras["all_hazards"]``; pedestrians
        ``extras["pedestrians"]``, ``"oncoming"`` cars and vehicles driving against the road
        ``extras["oncoming"]``; and every road user that is not a standing obstacle also
        ``extras["road_users"]`` as a :class:`constraints.RoadUserTrack`.

        Parameters
        ----------
        frenet_state
            The ego's road-frame state ``(s, d, heading_error, speed, steer)``.
        perceived_objects
            What perception reports now (see :meth:`plan`).
        """
        perceived_objects = validate_objects(perceived_objects)
        hazards: list[Hazard] = []
        obstacles: list[Hazard] = []
        pedestrians: list[PerceivedObject] = []
        oncoming: list[PerceivedObject] = []
        road_users: list[RoadUserTrack] = []
        for obj in perceived_objects:
            info = road_user_kind(obj.kind)
            bucket = _bucket(obj, info)
            if bucket is _Bucket.HAZARD:
                hazards.append(self._hazard(obj))
            elif bucket is _Bucket.OBSTACLE:
                obstacles.extend(self._obstacle_pieces(obj, info))
            else:
                if bucket is _Bucket.PEDESTRIAN:
                    pedestrians.append(obj)
                elif bucket is _Bucket.ONCOMING:
                    oncoming.append(obj)
                road_users.append(road_user_from_object(obj, info))
        # The same rule the learned generator applies to every caller (constraints.relevant_hazards).
        relevant = relevant_hazards(hazards, self.layout.lane_width_m,
                                    self.settings.hazard_relevance_m)
        # A hazard that leaves too little of the lane for the body stands in it, not beside it: the
        # static-obstacle generator passes it through the free gap or stops, whatever a learned
        # envelope for a hazard beside the lane would say.
        half = 0.5 * self.layout.lane_width_m
        relevant = tuple(h for h in relevant
                         if lane_free_width_m(h, -half, half, _IN_LANE_MARGIN_M) >= self._clear_width_m)
        speed = max(float(frenet_state[3]), 0.0)
        return ConstraintContext(
            ego_s_m=float(frenet_state[0]), ego_d_m=float(frenet_state[1]),
            ego_heading_rad=float(frenet_state[2]), ego_speed_mps=speed, layout=self.layout,
            hazards=tuple(relevant), horizon_s=self.settings.horizon_s,
            min_horizon_m=self.settings.min_horizon_m, road=self.road,
            extras={"pedestrians": tuple(pedestrians), "oncoming": tuple(oncoming),
                    "all_hazards": (*hazards, *obstacles),
                    "road_users": tuple(road_users)},
        )

    def _hazard(self, obj: Any) -> Hazard:
        """The stack's hazard for a perceived one, the same object while it stays in view."""
        # One hazard type for the whole stack (scenarios.Hazard); the side the scene says
        # (scenarios.ObservedObject.side), the sign of d otherwise.
        side = getattr(obj, "side", "")
        key = (float(obj.s_m), float(obj.d_m), float(obj.length_m), float(obj.width_m),
               side if isinstance(side, str) else repr(side))
        hazard = self._observed.get(key)
        if hazard is None:
            # Built from the side as given: Hazard.observed says what is wrong with it.
            hazard = Hazard.observed(self.road, *key[:4], side)
            if len(self._observed) >= _OBSERVED_HAZARDS_KEPT:
                self._observed.clear()
            self._observed[key] = hazard
        return hazard

    def _obstacle_pieces(self, obj: Any, info: RoadUserKindInfo) -> list[Hazard]:
        """A standing obstacle's footprint as hazards ``scenarios.Hazard`` can hold.

        The part of its lateral span within :data:`_OBSTACLE_REACH_M` of the road (none when it
        stands further off), cut into pieces of at most :data:`_OBSTACLE_PIECE_M` along the road:
        a building beside the road or a long barrier keeps the body clear of all of it.
        """
        road = self.road
        d_lo = max(float(obj.d_m) - 0.5 * float(obj.width_m), road.right_edge_d_m - _OBSTACLE_REACH_M)
        d_hi = min(float(obj.d_m) + 0.5 * float(obj.width_m), road.left_edge_d_m + _OBSTACLE_REACH_M)
        if d_hi <= d_lo:
            return []
        s_lo = float(obj.s_m) - 0.5 * float(obj.length_m)
        n = max(1, math.ceil(float(obj.length_m) / _OBSTACLE_PIECE_M))
        piece = float(obj.length_m) / n
        return [Hazard(s_lo + (i + 0.5) * piece, 0.5 * (d_lo + d_hi), piece, d_hi - d_lo, info.name,
                       "near", "right" if d_lo + d_hi < 0 else "left") for i in range(n)]

    def _lateral_reference(self, frenet_state: np.ndarray, envelopes: dict[str, Envelope | None]
                           ) -> np.ndarray:
        mpc = self.settings.mpc
        n = mpc.horizon_steps
        name = self.reference_generator
        envelope = envelopes.get(name) if name is not None else None
        if envelope is None:
            return np.full(n + 1, float(mpc.lateral_offset_m))
        previous = self.controller.previous_plan
        if previous is not None and previous.states.shape[0] == n + 1:
            s_pred = np.empty(n + 1)
            s_pred[:-1] = previous.states[1:, 0]
            s_pred[-1] = s_pred[-2]
            np.maximum(s_pred, frenet_state[0], out=s_pred)
        else:
            s_pred = frenet_state[0] + max(frenet_state[3], 1.0) * mpc.dt_s * np.arange(n + 1)
        # The corridor's centre where both sides are bounded, the preferred offset elsewhere.
        return envelope.centre_at(s_pred, float(mpc.lateral_offset_m))

    def _outside_road_m(self, frenet_state: np.ndarray) -> float:
        """How far a road-frame state lies outside the road: past its edges, start or end [m]."""
        s, d = float(frenet_state[0]), float(frenet_state[1])
        right, left = self.road.right_edge_d_m, self.road.left_edge_d_m
        if self.road.lane_width_profile is not None:
            right, left = float(self.road.right_edge_at(s)), float(self.road.left_edge_at(s))
        return max(-s, s - self._path.length_m, right - d, d - left, 0.0)

    def _check_ego_ranges(self, ego_state: np.ndarray) -> None:
        """Refuse an ego state outside :data:`EGO_RANGES` or the steering limit (with the range)."""
        values = ego_state.tolist()
        for value, (name, (low, high, unit)) in zip(values, EGO_RANGES.items(), strict=False):
            if not low <= value <= high:
                raise InvalidInputError(f"ego_state {name} must lie in [{low:g}, {high:g}] {unit}, "
                                        f"got {value:g} {unit}")
        limit = self.params.max_steer_rad + STEER_MARGIN_RAD
        if not -limit <= values[4] <= limit:
            raise InvalidInputError(f"ego_state steer must lie in [{-limit:g}, {limit:g}] rad (the vehicle's "
                                    f"steering limit + {STEER_MARGIN_RAD:g}), got {values[4]:g} rad")

    def plan(self, ego_state: np.ndarray, perceived_objects: Sequence[PerceivedObject] = ()) -> PlannerResult:
        """One planning cycle from a Cartesian ego state (x, y, heading, speed, steer).

        Parameters
        ----------
        ego_state
            Rear-axle state in the world frame, shape (5,): x [m], y [m], heading [rad], speed
            [m/s], steering angle [rad], each within :data:`EGO_RANGES` (the steering angle
            within the vehicle's limit + :data:`STEER_MARGIN_RAD`).
        perceived_objects
            What perception reports now (only visible objects: the planner never peeks); each
            attribute within :data:`OBJECT_RANGES`.

        Raises
        ------
        InvalidInputError
            An entry of the state or an object's attribute that is not a finite number in its
            range; the message names it and gives the range.

        Safe to call from several threads: cycles run one at a time (see :class:`Planner`).
        """
        with self._lock:
            return self._plan_cycle(ego_state, perceived_objects)

    def _plan_cycle(self, ego_state: np.ndarray,
                    perceived_objects: Sequence[PerceivedObject]) -> PlannerResult:
        """:meth:`plan` without the lock (the caller holds it)."""
        t0 = time.perf_counter()
        cycle = self._cycle
        self._cycle += 1
        ego_state = require_finite_array("ego_state", ego_state, (5,))
        self._check_ego_ranges(ego_state)
        frenet = self.to_frenet(ego_state)
        context = self.context(frenet, perceived_objects)
        t1 = time.perf_counter()
        aggregate = self.aggregator.aggregate(context)
        envelopes = {r.name: r.last for r in self._traced}
        failed = {r.name: r.failure for r in self._traced if r.failure is not None}
        lateral_ref = self._lateral_reference(frenet, envelopes)
        t2 = time.perf_counter()
        speed_ref = (self.settings.speed_reference_mps if self.settings.speed_reference_mps is not None
                     else self.layout.speed_limit_mps)
        speed_ref = float(speed_ref)
        off_road = self._outside_road_m(frenet)
        if off_road > self.settings.max_off_road_m:
            plan = self.controller.stop(frenet, aggregate, self._curvature, SolverStatus.OFF_ROAD,
                                        f"{off_road:.3g} m outside the road's frame (limit "
                                        f"{self.settings.max_off_road_m:g} m)")
            _LOG.warning("ego %.3g m outside the road's frame: braking, steering held", off_road)
        elif math.isfinite(sum(frenet.tolist())):
            # What the controller would check is the planner's own making: the road-frame state
            # (finite, just checked), the aggregate (valid), the curvature, a finite lateral
            # reference and a speed reference within [0, 70] m/s (the road's limit or the
            # settings', both checked when they were made).
            plan = self.controller.solve_prepared(frenet, aggregate, self._curvature, speed_ref,
                                                   lateral_ref)
        else:  # the controller's checks say what is wrong
            plan = self.controller.solve(frenet, aggregate, self._curvature, speed_ref_mps=speed_ref,
                                         lateral_ref_m=lateral_ref)
        t3 = time.perf_counter()
        return PlannerResult(plan=plan, envelopes=envelopes, aggregate=aggregate, context=context,
                             frenet_state=frenet, lateral_reference_m=lateral_ref,
                             timings_s={"perception": t1 - t0, "generators": t2 - t1, "mpc": t3 - t2,
                                        "total": t3 - t0}, failed_generators=failed, cycle=cycle)
