"""Scene objects: parked hazards, the pedestrian hidden behind one, and oncoming vehicles.

Positions are given in the road frame (``s`` along the reference path, ``d`` positive left).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
import shapely

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.road import Road

__all__ = [
    "HAZARD_SIZES_M",
    "PEDESTRIAN_TRIGGERS",
    "Hazard",
    "OncomingVehicle",
    "Pedestrian",
    "hazard_lateral_offset_m",
    "rectangle_footprint",
]

HAZARD_SIZES_M: dict[str, tuple[float, float]] = {"van": (5.2, 2.0), "truck": (9.0, 2.5)}
"""Default (length, width) [m] of the study's hazard kinds."""

Closeness = Literal["near", "far"]
PedestrianTrigger = Literal["tta", "aimed"]
PEDESTRIAN_TRIGGERS: tuple[str, ...] = ("tta", "aimed")
"""When a pedestrian walks out: at a time to arrival, or aimed at the car (see :class:`Pedestrian`)."""
Side = Literal["right", "left"]

NEAR_FRACTION_ON_LANE = 0.10
"""Share of a *near* hazard's width that stands on the driving lane (the paper's ~10 %)."""
FAR_GAP_M = 0.30
"""Gap between the lane edge and a *far* hazard's lane-side flank: clearly on the curb [m]."""


def hazard_lateral_offset_m(road: Road, width_m: float, closeness: str, side: str = "right") -> float:
    """Lateral offset ``d`` of a parked hazard's centre for a given closeness [m].

    ``side`` is the road edge it is parked at: ``"right"`` the right curb, ``"left"`` the left
    road edge (on a two-lane street, beyond the left lane, not in it). *near*: 10 % of its width
    on the road at that edge; *far*: its road-side flank 0.3 m beyond the edge, on the curb.

    Parameters
    ----------
    road
        The road (its edges and lane width).
    width_m
        Width of the hazard [m].
    closeness
        ``"near"`` or ``"far"``.
    side
        ``"right"`` or ``"left"`` road edge.
    """
    if closeness not in ("near", "far"):
        raise InvalidInputError(f"closeness must be 'near' or 'far', got {closeness!r}")
    if side not in ("right", "left"):
        raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}")
    # Distance of the centre beyond the edge, outwards (positive: off the road).
    outward = ((0.5 - NEAR_FRACTION_ON_LANE) * width_m if closeness == "near"
               else FAR_GAP_M + 0.5 * width_m)
    return road.right_edge_d_m - outward if side == "right" else road.left_edge_d_m + outward


@dataclass(frozen=True)
class Hazard:
    """A parked vehicle that occludes the curb side of the road."""

    s_m: float
    """Arc length of its centre along the reference path [m]."""
    d_m: float
    """Lateral offset of its centre [m], positive left."""
    length_m: float = 5.2
    """Length along the road [m]."""
    width_m: float = 2.0
    """Width across the road [m]."""
    kind: str = "van"
    """Kind label, e.g. ``"van"`` or ``"truck"``."""
    closeness: Closeness = "near"
    """``"near"`` (partly on the driving lane) or ``"far"`` (clearly on the curb)."""
    side: Side = "right"
    """Side of the road it is parked on."""

    def __post_init__(self) -> None:
        require_range("s_m", self.s_m, -1e6, 1e6, unit="m")
        require_range("d_m", self.d_m, -50.0, 50.0, unit="m")
        require_range("length_m", self.length_m, 0.0, 30.0, unit="m")
        require_range("width_m", self.width_m, 0.0, 10.0, unit="m")
        if not isinstance(self.kind, str) or not self.kind:
            raise InvalidInputError(f"kind must be a non-empty string, got {self.kind!r}")
        if self.closeness not in ("near", "far"):
            raise InvalidInputError(f"closeness must be 'near' or 'far', got {self.closeness!r}")
        if self.side not in ("right", "left"):
            raise InvalidInputError(f"side must be 'right' or 'left', got {self.side!r}")

    @classmethod
    def observed(cls, road: Road, s_m: float, d_m: float, length_m: float, width_m: float,
                 side: str = "", kind: str = "seen") -> Hazard:
        """A hazard as perception reports it: its closeness is read off the road.

        *near* when its road-side flank stands on the road, else *far*; ``side`` is the road
        edge it is parked at (the sign of ``d`` when perception does not say).

        Parameters
        ----------
        road
            The road it stands on (its edges decide near or far).
        s_m
            Centre along the road [m].
        d_m
            Lateral offset of the centre [m], positive left.
        length_m
            Length along the road [m].
        width_m
            Width across the road [m].
        side
            ``"right"`` or ``"left"``: the road edge it is parked at; empty for the sign of
            ``d_m``.
        kind
            Its kind (a label, ``"seen"`` when perception gives none).
        """
        chosen = side or ("right" if d_m < 0 else "left")
        inner = d_m + (0.5 if chosen == "right" else -0.5) * width_m
        on_road = inner > road.right_edge_d_m if chosen == "right" else inner < road.left_edge_d_m
        return cls(float(s_m), float(d_m), float(length_m), float(width_m), kind,
                   "near" if on_road else "far", cast(Side, chosen))

    @classmethod
    def parked(
        cls,
        road: Road,
        s_m: float,
        kind: str = "van",
        closeness: str = "near",
        side: str = "right",
        length_m: float | None = None,
        width_m: float | None = None,
    ) -> Hazard:
        """A hazard of a study kind parked at ``s_m`` at the ``side`` road edge.

        With the lateral offset its closeness implies (:func:`hazard_lateral_offset_m`).

        Parameters
        ----------
        road
            The road it is parked on.
        s_m
            Centre along the road [m].
        kind
            A study kind, ``"van"`` or ``"truck"`` (sets the default size).
        closeness
            ``"near"`` (10 % of its width on the lane) or ``"far"`` (clear of the road).
        side
            ``"right"`` or ``"left"`` road edge.
        length_m
            Length [m]; the kind's when None.
        width_m
            Width [m]; the kind's when None.
        """
        if (length_m is None or width_m is None) and kind not in HAZARD_SIZES_M:
            raise InvalidInputError(
                f"kind {kind!r} has no default size; give length_m and width_m or use one of "
                f"{sorted(HAZARD_SIZES_M)}"
            )
        default = HAZARD_SIZES_M.get(kind, (0.0, 0.0))
        length = default[0] if length_m is None else length_m
        width = default[1] if width_m is None else width_m
        d_m = hazard_lateral_offset_m(road, width, closeness, side)  # checks closeness and side
        return cls(s_m, d_m, length, width, kind, cast(Closeness, closeness), cast(Side, side))

    @property
    def sign(self) -> float:
        """+1 for a right-side hazard (evasion goes left), -1 for a left-side one."""
        return 1.0 if self.side == "right" else -1.0

    @property
    def rear_s_m(self) -> float:
        """Arc length of its rear end (first reached by the ego) [m]."""
        return self.s_m - 0.5 * self.length_m

    @property
    def front_s_m(self) -> float:
        """Arc length of its front end [m]."""
        return self.s_m + 0.5 * self.length_m

    @property
    def inner_edge_d_m(self) -> float:
        """Lateral offset of its flank facing the road centre [m]."""
        return self.d_m + self.sign * 0.5 * self.width_m

    def footprint(self, road: Road) -> shapely.Polygon:
        """World-frame footprint polygon (follows the road's curvature).

        Parameters
        ----------
        road
            The road whose frame the hazard's ``s``/``d`` are in.
        """
        return rectangle_footprint(road, self.s_m, self.d_m, self.length_m, self.width_m)

    def footprint_frenet(self) -> np.ndarray:
        """Corners ``(s, d)`` of its road-frame box, shape (4, 2), counter-clockwise."""
        s0, s1 = self.rear_s_m, self.front_s_m
        d0, d1 = self.d_m - 0.5 * self.width_m, self.d_m + 0.5 * self.width_m
        return np.array([[s0, d0], [s1, d0], [s1, d1], [s0, d1]])

    def mirrored(self) -> Hazard:
        """The same hazard on the other side of the lane centre line."""
        return Hazard(
            self.s_m,
            -self.d_m,
            self.length_m,
            self.width_m,
            self.kind,
            self.closeness,
            "left" if self.side == "right" else "right",
        )


def rectangle_footprint(
    road: Road, s_m: float, d_m: float, length_m: float, width_m: float, samples: int = 5
) -> shapely.Polygon:
    """World polygon of a road-aligned box centred at ``(s.

    D)``, its long sides sampled along the road so it bends with the path.
    """
    path = road.reference_path
    if samples == 2:
        s0, s1 = s_m - 0.5 * length_m, s_m + 0.5 * length_m
        d0, d1 = d_m - 0.5 * width_m, d_m + 0.5 * width_m
        return shapely.Polygon(
            [tuple(map(float, path.to_cartesian(s, d))) for s, d in ((s0, d0), (s1, d0), (s1, d1), (s0, d1))]
        )
    s = np.linspace(s_m - 0.5 * length_m, s_m + 0.5 * length_m, samples)
    right = road.reference_path.to_cartesian(s, np.full(samples, d_m - 0.5 * width_m))
    left = road.reference_path.to_cartesian(s[::-1], np.full(samples, d_m + 0.5 * width_m))
    xs = np.concatenate([right[0], left[0]])
    ys = np.concatenate([right[1], left[1]])
    return shapely.Polygon(np.column_stack([xs, ys]))


@dataclass(frozen=True)
class Pedestrian:
    """A pedestrian waiting just ahead of a hazard, hidden from the ego, who may walk out.

    The pedestrian stands ``gap_m`` ahead of the hazard's front end, laterally at the hazard's
    centre, and walks across the road (away from the hazard's side) once triggered:

    * ``trigger="tta"``: when the ego's time to arrive at the pedestrian (front bumper to its
      near edge, at the current speed) drops to ``trigger_tta_s``, or the distance to
      ``trigger_distance_m``. The ego's lateral position plays no part, so a car that is
      already offset away from the hazard meets a pedestrian who has further to walk.
    * ``trigger="aimed"``: timed, as in Euro NCAP's pedestrian tests, so that with no reaction
      the pedestrian's centre reaches the car's predicted footprint (the ego holding its speed
      and lateral position) at ``aim_fraction`` of its width from the near side just as the
      front bumper arrives: every car meets the same conflict wherever it drives.
    """

    hazard_index: int = 0
    """Index of the hazard it hides behind."""
    emergence_probability: float = 0.3
    """Probability that it walks out in a run (the paper's 30 %)."""
    walking_speed_mps: float = 1.4
    """Walking speed [m/s]; 1.2-1.5 m/s is typical for adults crossing a street."""
    trigger_tta_s: float | None = 2.0
    """Walk out when the ego's time to arrive at the pedestrian's ``s`` drops to this [s]."""
    trigger_distance_m: float | None = None
    """Walk out when the ego is this close along the road [m]; the earlier trigger wins."""
    gap_m: float = 0.4
    """Gap between the hazard's front end and the pedestrian's body [m]."""
    radius_m: float = 0.3
    """Radius of the pedestrian's footprint disc [m]."""
    trigger: PedestrianTrigger = "tta"
    """``"tta"`` (time to arrival / distance) or ``"aimed"`` (at the car's footprint)."""
    aim_fraction: float = 0.5
    """Aimed trigger: where across the car's front the pedestrian is aimed, from its near side
    (0) to its far side (1); Euro NCAP uses 0.25, 0.5 and 0.75."""

    def __post_init__(self) -> None:
        if self.trigger not in PEDESTRIAN_TRIGGERS:
            raise InvalidInputError(f"trigger must be one of {list(PEDESTRIAN_TRIGGERS)}, "
                                    f"got {self.trigger!r}")
        require_range("aim_fraction", self.aim_fraction, 0.0, 1.0, low_inclusive=True, high_inclusive=True)
        if not isinstance(self.hazard_index, int) or self.hazard_index < 0:
            raise InvalidInputError(f"hazard_index must be a non-negative integer, got {self.hazard_index!r}")
        require_range("emergence_probability", self.emergence_probability, 0.0, 1.0, low_inclusive=True)
        require_range("walking_speed_mps", self.walking_speed_mps, 0.0, 5.0, unit="m/s")
        if self.trigger_tta_s is None and self.trigger_distance_m is None:
            raise InvalidInputError("a pedestrian needs trigger_tta_s or trigger_distance_m; both are None")
        if self.trigger_tta_s is not None:
            require_range("trigger_tta_s", self.trigger_tta_s, 0.0, 60.0, unit="s")
        if self.trigger_distance_m is not None:
            require_range("trigger_distance_m", self.trigger_distance_m, 0.0, 500.0, unit="m")
        require_range("gap_m", self.gap_m, 0.0, 20.0, low_inclusive=True, unit="m")
        require_range("radius_m", self.radius_m, 0.0, 2.0, unit="m")

    def start_position(self, hazard: Hazard) -> tuple[float, float]:
        """Road-frame ``(s, d)`` where it waits [m].

        Parameters
        ----------
        hazard
            The hazard it waits behind.
        """
        return hazard.front_s_m + self.gap_m + self.radius_m, hazard.d_m


@dataclass(frozen=True)
class OncomingVehicle:
    """A car driving against the ego's direction in another lane of a two-way road."""

    s_start_m: float
    """Arc length of its centre at time zero [m]."""
    lane: int = 1
    """Lane index it drives in (0 = ego lane)."""
    speed_mps: float = 10.0
    """Constant speed [m/s], towards decreasing ``s``."""
    length_m: float = 4.7
    """Body length [m]."""
    width_m: float = 1.85
    """Body width [m]."""

    def __post_init__(self) -> None:
        require_range("s_start_m", self.s_start_m, -1e6, 1e6, unit="m")
        if not isinstance(self.lane, int) or self.lane < 0:
            raise InvalidInputError(f"lane must be a non-negative integer, got {self.lane!r}")
        require_range("speed_mps", self.speed_mps, 0.0, 70.0, low_inclusive=True, unit="m/s")
        require_range("length_m", self.length_m, 0.0, 30.0, unit="m")
        require_range("width_m", self.width_m, 0.0, 5.0, unit="m")

    def s_at(self, t_s: float) -> float:
        """Arc length of its centre at time ``t`` [m].

        Parameters
        ----------
        t_s
            Time since the start of the run [s].
        """
        return self.s_start_m - self.speed_mps * t_s
