"""What every constraint generator reads: the road's layout, the perceived hazards and the ego.

* :class:`RoadLayout` — the lateral layout of the road section in the road frame (lanes, road
  type, speed limit);
* :class:`ConstraintContext` — one cycle's input to the generators: the ego in the road frame,
  the layout, the hazards, the horizon and free ``extras`` (road users and the like);
* :class:`HazardLike` — what a generator reads of a perceived hazard;
* :class:`PerceivedObject` — what the planner and the generators read of any perceived object;
* :class:`OncomingLike` — what a generator reads of an oncoming car;
* :func:`relevant_hazards` — the hazards next to the ego lane, the one rule by which the learned
  envelope and the planner's context both pick the hazards that shape pre-emptive behaviour.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Protocol, TypeVar, cast

import numpy as np

from constraints._hazard_geometry import hazard_side_sign
from preempt_base import InvalidInputError
from preempt_base.validation import require_finite, require_range
from scenarios import LaneGeometry, Road

if TYPE_CHECKING:  # the track imports nothing of this module; only the annotation needs it
    from constraints.road_users import RoadUserTrack

__all__ = ["ConstraintContext", "HazardLike", "OncomingLike", "PerceivedObject", "RoadLayout",
           "relevant_hazards"]


@dataclass(frozen=True)
class RoadLayout(LaneGeometry):
    """Lateral layout of a straight road section in the road frame (the shared conventions)."""

    lane_width_m: float = 3.5
    """Width of one lane [m]."""
    n_lanes: int = 2
    """Number of lanes; lane 0 is the ego's, its centre line is d = 0."""
    road_type: str = "uni"
    """``"uni"`` (one-way) or ``"bi"`` (two-way, the other lanes carry opposing traffic)."""
    speed_limit_mps: float = np.inf
    """Legal speed limit [m/s]."""

    def __post_init__(self) -> None:
        require_range("lane_width_m", self.lane_width_m, 0.0, 10.0, unit="m")
        if not isinstance(self.n_lanes, int) or self.n_lanes < 1:
            raise InvalidInputError(f"n_lanes must be an integer >= 1, got {self.n_lanes!r}")
        if self.road_type not in ("uni", "bi"):
            raise InvalidInputError(f"road_type must be 'uni' or 'bi', got {self.road_type!r}")
        if not self.speed_limit_mps > 0:
            raise InvalidInputError(f"speed_limit_mps must be > 0, got {self.speed_limit_mps!r}")

    @classmethod
    def from_road(cls, road: Road) -> RoadLayout:
        """The layout of a ``scenarios.Road``.

        Parameters
        ----------
        road
            The road (its lane width, lane count, traffic and speed limit are read).
        """
        return cls(lane_width_m=float(road.lane_width_m), n_lanes=int(road.n_lanes),
                   road_type=str(road.traffic), speed_limit_mps=float(road.speed_limit_mps))


@dataclass(frozen=True)
class ConstraintContext:
    """What a generator may look at: ego state in the road frame, the road, hazards, horizon."""

    ego_s_m: float
    """Ego position along the road [m]."""
    ego_d_m: float
    """Ego lateral offset [m], positive left."""
    ego_heading_rad: float
    """Ego heading relative to the road's direction [rad]."""
    ego_speed_mps: float
    """Ego speed [m/s]."""
    layout: RoadLayout = field(default_factory=RoadLayout)
    """Lanes, road type and speed limit."""
    hazards: tuple[HazardLike, ...] = ()
    """Perceived hazards (``scenarios.Hazard`` or anything with ``s_m``, ``d_m``, ``length_m``,
    ``width_m``, ``side``)."""
    horizon_s: float = 5.0
    """Time horizon [s]."""
    min_horizon_m: float = 30.0
    """Shortest distance horizon [m]."""
    road: Road | None = None
    """The full road object when one is known (for generators that need its geometry)."""
    extras: dict[str, object] = field(default_factory=dict)
    """Free slot for generators registered by users (perception outputs and the like). Values
    are whatever their producer puts there, so a reader states the type it relies on: the
    planner's keys (``all_hazards``, ``pedestrians``, ``oncoming``, ``road_users``) are
    described in ``planner.Planner.context`` and read through :attr:`all_hazards`,
    :attr:`oncoming` and :attr:`road_users`."""

    def __post_init__(self) -> None:
        # One expression for the usual case (a planner builds a context every cycle); anything
        # it does not pass goes through the checks that say what is wrong.
        try:
            plain = (math.isfinite(self.ego_s_m) and math.isfinite(self.ego_d_m)
                     and math.isfinite(self.ego_heading_rad) and 0.0 <= self.ego_speed_mps <= 100.0
                     and 0.0 < self.horizon_s <= 60.0 and 0.0 < self.min_horizon_m <= 1e3)
        except TypeError:
            plain = False
        if not plain:
            require_finite("ego_s_m", self.ego_s_m)
            require_finite("ego_d_m", self.ego_d_m)
            require_finite("ego_heading_rad", self.ego_heading_rad)
            require_range("ego_speed_mps", self.ego_speed_mps, 0.0, 100.0, low_inclusive=True,
                          unit="m/s")
            require_range("horizon_s", self.horizon_s, 0.0, 60.0, unit="s")
            require_range("min_horizon_m", self.min_horizon_m, 0.0, 1e3, unit="m")
        if not isinstance(self.layout, RoadLayout):
            raise InvalidInputError("layout must be a RoadLayout (use RoadLayout.from_road(road))")
        object.__setattr__(self, "hazards", tuple(self.hazards))
        # Worked out once per context (its fields are frozen): every generator and the
        # aggregator ask for the horizon's end, a dozen times a cycle. Stored here rather than
        # on first use: Python 3.11's cached_property takes a lock on that first use (3 us).
        horizon = max(self.ego_speed_mps * self.horizon_s, self.min_horizon_m)
        self.__dict__["horizon_m"] = horizon
        self.__dict__["s_end_m"] = self.ego_s_m + horizon

    @cached_property
    def horizon_m(self) -> float:
        """Distance horizon: speed times the time horizon, at least ``min_horizon_m`` [m]."""
        return max(self.ego_speed_mps * self.horizon_s, self.min_horizon_m)

    @cached_property
    def s_end_m(self) -> float:
        """Road position at the end of the distance horizon [m]."""
        return self.ego_s_m + self.horizon_m

    # The planner's keys of ``extras`` (planner.Planner.context fills them), read in one place
    # with the types the generators rely on.
    @property
    def all_hazards(self) -> Sequence[HazardLike]:
        """Every perceived hazard and standing obstacle, beside the ego lane or not.

        ``extras["all_hazards"]``; :attr:`hazards` when the producer did not set it.
        """
        return cast("Sequence[HazardLike]", self.extras.get("all_hazards", self.hazards))

    @property
    def oncoming(self) -> Sequence[OncomingLike]:
        """Oncoming cars and vehicles driving against the road (``extras["oncoming"]``, or none)."""
        return cast("Sequence[OncomingLike]", self.extras.get("oncoming", ()))

    @property
    def road_users(self) -> Sequence[RoadUserTrack]:
        """Every road user that is not a standing obstacle (``extras["road_users"]``, or none)."""
        return cast("Sequence[RoadUserTrack]", self.extras.get("road_users", ()))


class HazardLike(Protocol):
    """What the generator reads of a perceived hazard (``scenarios.Hazard`` satisfies it).

    Read-only members, so frozen dataclasses satisfy it too.
    """

    @property
    def s_m(self) -> float:
        """Centre along the road [m]."""

    @property
    def d_m(self) -> float:
        """Lateral offset of the centre [m], positive left."""

    @property
    def length_m(self) -> float:
        """Length along the road [m]."""

    @property
    def width_m(self) -> float:
        """Width across the road [m]."""

    @property
    def side(self) -> str:
        """``"right"`` or ``"left"``."""


class PerceivedObject(Protocol):
    """What every perceived object offers (``scenarios.ObservedObject`` satisfies it).

    The planner checks the rest at its boundary (``planner.OBJECT_FIELDS``): the footprint
    (``length_m``, ``width_m`` or a pedestrian's ``radius_m``) and the optional velocities
    depend on the kind, so they are not part of this protocol.
    """

    @property
    def kind(self) -> str:
        """Kind of road user (a name of ``scenarios.ROAD_USER_KINDS``; others are obstacles)."""

    @property
    def s_m(self) -> float:
        """Centre along the road [m]."""

    @property
    def d_m(self) -> float:
        """Lateral offset of the centre [m], positive left."""


class OncomingLike(Protocol):
    """What a generator reads of an oncoming car (``scenarios.ObservedObject`` satisfies it)."""

    @property
    def s_m(self) -> float:
        """Centre along the road [m]."""

    @property
    def d_m(self) -> float:
        """Lateral offset of the centre [m], positive left."""

    @property
    def vs_mps(self) -> float:
        """Velocity along the road [m/s], negative when it drives against the road's direction."""

    @property
    def length_m(self) -> float:
        """Length along the road [m]."""

    @property
    def width_m(self) -> float:
        """Width across the road [m]."""


_H = TypeVar("_H", bound=HazardLike)


def relevant_hazards(hazards: Sequence[_H], lane_width_m: float, relevance_m: float = 1.0
                     ) -> tuple[_H, ...]:
    """The hazards next to the ego lane: those whose lane-side flank is within ``relevance_m``.

    The ego lane is centred on ``d = 0`` with width ``lane_width_m``; a hazard's lane-side flank
    is its left side for a hazard on the right and its right side for one on the left. Hazards
    beyond (a van at the far curb of a one-way street, one across the oncoming lane) shaped no
    demonstrated behaviour, so they shape no learned envelope. Nor does a hazard standing across
    the lane's centre line (an obstacle in the lane, not beside it) or anything overlapping it
    along the road: no learned model covers them, and
    :class:`constraints.StaticObstacleGenerator` passes or stops for those.

    Parameters
    ----------
    hazards
        Perceived hazards.
    lane_width_m
        Width of the ego lane [m].
    relevance_m
        How far outside the ego lane's edges a flank may be [m].
    """
    half = 0.5 * float(lane_width_m)
    low, high = -half - relevance_m, half + relevance_m
    beside = [h for h in hazards if low <= h.d_m + hazard_side_sign(h) * 0.5 * h.width_m <= high]
    blocking = [h for h in hazards if abs(h.d_m) < 0.5 * h.width_m]
    return tuple(h for h in beside
                 if not any(abs(h.s_m - b.s_m) < 0.5 * (h.length_m + b.length_m) for b in blocking))
