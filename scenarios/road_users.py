"""The one table of road-user kinds: what each kind is, how big it is, and what it may do.

Every ``kind`` string that the world, the scenario loaders and the planner's perception input
use is a key of :data:`ROAD_USER_KINDS`. The names of physical kinds are CommonRoad's
``ObstacleType`` values (``commonroad.scenario.obstacle.ObstacleType``), so a CommonRoad
obstacle's type is its kind as it stands. Three further names are *roles* of the project's own
study street, kept because its files, demonstrations and simulated drivers speak of them:

* ``"hazard"``: a parked vehicle beside the road that may hide a pedestrian (the paper's van or
  truck), a :class:`scenarios.Hazard`;
* ``"oncoming"``: a car driving against the ego in the other lane of a two-way street;
* ``"van"``: a van, the study's smaller hazard vehicle (CommonRoad has no van type).

A kind that the planner has no special rule for is an obstacle with its footprint: the planner
keeps its body clear of it and never raises for it. :func:`road_user_kind` maps any string to its
table entry, and an unknown string to ``"unknown"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from preempt_base import InvalidInputError

__all__ = [
    "ROAD_USER_KINDS",
    "Mobility",
    "RoadUserKind",
    "RoadUserKindInfo",
    "road_user_kind",
]


class Mobility(StrEnum):
    """How a kind of road user moves."""

    VEHICLE = "vehicle"
    """Drives on the carriageway: cars, trucks, buses, two-wheelers, trains."""
    VULNERABLE = "vulnerable"
    """Walks or rides and may leave the carriageway: pedestrians and cyclists."""
    STATIC = "static"
    """Never moves: parked vehicles, construction zones, buildings, pillars, road boundaries."""


@dataclass(frozen=True)
class RoadUserKindInfo:
    """One row of :data:`ROAD_USER_KINDS`."""

    name: str
    """The kind string (CommonRoad's ``ObstacleType`` value for a physical kind)."""
    mobility: Mobility
    """How it moves."""
    length_m: float
    """Typical footprint length, used when a source gives no size [m]."""
    width_m: float
    """Typical footprint width, used when a source gives no size [m]."""
    blocks_sight: bool
    """Its footprint blocks the ego's line of sight (every vehicle does, moving or parked)."""
    may_hide_pedestrian: bool
    """Standing still beside the ego lane, it is a hazard that may hide someone: it is handed to
    the learned generator."""
    commonroad_type: str | None
    """CommonRoad's ``ObstacleType`` value it maps to on export (None: written as ``unknown``)."""
    description: str
    """What it is, in a few words."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"a road-user kind needs a non-empty name, got {self.name!r}")
        if not (self.length_m > 0.0 and self.width_m > 0.0):
            raise InvalidInputError(f"road-user kind {self.name!r}: length_m and width_m must be "
                                    f"positive, got {self.length_m!r} x {self.width_m!r}")

    @property
    def is_vehicle(self) -> bool:
        """True for a kind that drives on the carriageway (or a parked one)."""
        return self.mobility is Mobility.VEHICLE or self.name in _PARKED_NAMES

    @property
    def is_vulnerable(self) -> bool:
        """True for pedestrians and cyclists."""
        return self.mobility is Mobility.VULNERABLE


class RoadUserKind(StrEnum):
    """Every kind name of :data:`ROAD_USER_KINDS` (``RoadUserKind.CAR == "car"``)."""

    CAR = "car"
    TRUCK = "truck"
    BUS = "bus"
    TAXI = "taxi"
    MOTORCYCLE = "motorcycle"
    BICYCLE = "bicycle"
    PEDESTRIAN = "pedestrian"
    PRIORITY_VEHICLE = "priorityVehicle"
    TRAIN = "train"
    PARKED_VEHICLE = "parkedVehicle"
    CONSTRUCTION_ZONE = "constructionZone"
    ROAD_BOUNDARY = "roadBoundary"
    BUILDING = "building"
    PILLAR = "pillar"
    MEDIAN_STRIP = "median_strip"
    UNKNOWN = "unknown"
    HAZARD = "hazard"
    ONCOMING = "oncoming"
    VAN = "van"


_PARKED_NAMES = frozenset({RoadUserKind.PARKED_VEHICLE.value, RoadUserKind.HAZARD.value})

_V, _U, _S = Mobility.VEHICLE, Mobility.VULNERABLE, Mobility.STATIC

# name, mobility, length, width, blocks sight, may hide a pedestrian, CommonRoad type, description.
# Sizes: a mid-size car 4.5 x 1.8 m, a rigid truck 9 x 2.5 m, a city bus 12 x 2.55 m (the EU's
# 2.55 m width limit for buses), the study's van 5.2 x 2.0 m.
_ROWS: tuple[tuple[str, Mobility, float, float, bool, bool, str | None, str], ...] = (
    ("car", _V, 4.5, 1.8, True, True, "car", "a passenger car"),
    ("truck", _V, 9.0, 2.5, True, True, "truck", "a truck or lorry"),
    ("bus", _V, 12.0, 2.55, True, True, "bus", "a bus"),
    ("taxi", _V, 4.5, 1.8, True, True, "taxi", "a taxi"),
    ("motorcycle", _V, 2.2, 0.8, True, False, "motorcycle", "a motorcycle or scooter"),
    ("bicycle", _U, 1.8, 0.6, False, False, "bicycle", "a cyclist"),
    ("pedestrian", _U, 0.6, 0.6, False, False, "pedestrian", "a person on foot"),
    ("priorityVehicle", _V, 6.0, 2.2, True, True, "priorityVehicle", "an emergency vehicle"),
    ("train", _V, 30.0, 2.9, True, False, "train", "a tram or train"),
    ("parkedVehicle", _S, 4.5, 1.8, True, True, "parkedVehicle", "a vehicle parked at the kerb"),
    ("constructionZone", _S, 5.0, 2.0, True, True, "constructionZone", "road works"),
    ("roadBoundary", _S, 1.0, 1.0, False, False, "roadBoundary", "the edge of the road"),
    ("building", _S, 10.0, 10.0, True, False, "building", "a building"),
    ("pillar", _S, 0.5, 0.5, True, False, "pillar", "a pillar or post"),
    ("median_strip", _S, 10.0, 1.0, False, False, "median_strip", "a median strip"),
    ("unknown", _S, 1.0, 1.0, True, False, "unknown", "an obstacle of no known kind"),
    ("hazard", _S, 5.2, 2.0, True, True, "parkedVehicle",
     "the study's parked vehicle beside the lane that may hide a pedestrian"),
    ("oncoming", _V, 4.7, 1.85, True, False, "car", "the study's car driving against the ego"),
    ("van", _V, 5.2, 2.0, True, True, "car", "a van (the study's smaller parked hazard)"),
)

ROAD_USER_KINDS: dict[str, RoadUserKindInfo] = {
    row[0]: RoadUserKindInfo(*row) for row in _ROWS
}
"""Every road-user kind by name (see the module docstring)."""

if set(ROAD_USER_KINDS) != {k.value for k in RoadUserKind}:  # pragma: no cover - a table edit
    raise RuntimeError("ROAD_USER_KINDS and RoadUserKind list different kinds")


def road_user_kind(name: object) -> RoadUserKindInfo:
    """The table entry of a kind name; any name the table does not list is ``"unknown"``.

    A road user of a kind the project has no rule for is an obstacle with its footprint, so an
    unexpected name (a newer CommonRoad type, a typo in an embedder's perception) is never an
    error here.

    Parameters
    ----------
    name
        A kind name (anything: not a string gives ``"unknown"`` too).
    """
    if isinstance(name, StrEnum):
        name = name.value
    if isinstance(name, str):
        info = ROAD_USER_KINDS.get(name)
        if info is not None:
            return info
    return ROAD_USER_KINDS[RoadUserKind.UNKNOWN]
