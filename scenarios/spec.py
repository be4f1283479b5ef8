"""Scenario descriptions: the eight study scenarios and the TOML/JSON layout of a scenario.

Files are read and written through the format registry, :mod:`scenarios.io`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from preempt_base import InvalidInputError, ScenarioFileError
from preempt_base.file_limits import FILE_LIMITS
from preempt_base.validation import require_range
from scenarios.kerbside import ParkingArea
from scenarios.lane_width import MAX_WIDTH_KNOTS, LaneWidthProfile
from scenarios.objects import HAZARD_SIZES_M, Hazard, OncomingVehicle, Pedestrian
from scenarios.road import PathSegment, ReferencePath, Road

__all__ = [
    "STUDY_SCENARIO_NAMES",
    "ScenarioSpec",
    "parse_study_name",
    "scenario_from_dict",
    "study_scenario",
]

STUDY_SCENARIO_NAMES: tuple[str, ...] = tuple(
    f"{size}-{closeness}-{traffic}"
    for traffic in ("uni", "bi")
    for size in ("van", "truck")
    for closeness in ("near", "far")
)
"""The paper's 8 scenarios: ``f"{size}-{closeness}-{traffic}"``."""

SCENARIO_FORMAT_VERSION = 1

# Study layout along the road [m].
_STUDY_ROAD_LENGTH_M = 220.0
_STUDY_HAZARD_S_M = 110.0
_STUDY_APPROACH_M = 90.0
_STUDY_RUN_OUT_M = 35.0


@dataclass(frozen=True)
class ScenarioSpec:
    """Everything that defines one scenario: the road, what stands on it, and the ego's start."""

    name: str
    """Scenario name, e.g. ``"van-near-uni"``."""
    road: Road
    """The road driven along."""
    hazards: tuple[Hazard, ...] = ()
    """Parked hazards in driving order."""
    pedestrians: tuple[Pedestrian, ...] = ()
    """Pedestrians hidden behind hazards."""
    oncoming: tuple[OncomingVehicle, ...] = ()
    """Oncoming vehicles (two-way roads only)."""
    ego_start_s_m: float = 0.0
    """Arc length where the ego starts [m] (its rear axle)."""
    ego_start_d_m: float = 0.0
    """Lateral offset where the ego starts [m]."""
    ego_start_speed_mps: float = 10.0
    """Speed of the ego at the start [m/s]."""
    end_s_m: float = 200.0
    """A run ends when the ego's rear axle passes this arc length [m]."""
    max_duration_s: float = 40.0
    """A run ends at the latest after this long [s]."""
    description: str = field(default="", compare=False)
    """Free text for reports."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InvalidInputError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.road, Road):
            raise InvalidInputError(f"road must be a Road, got {type(self.road).__name__}")
        object.__setattr__(self, "hazards", tuple(self.hazards))
        object.__setattr__(self, "pedestrians", tuple(self.pedestrians))
        object.__setattr__(self, "oncoming", tuple(self.oncoming))
        for i, ped in enumerate(self.pedestrians):
            if ped.hazard_index >= len(self.hazards):
                raise InvalidInputError(
                    f"pedestrians[{i}].hazard_index is {ped.hazard_index} but there are only "
                    f"{len(self.hazards)} hazards"
                )
        for i, car in enumerate(self.oncoming):
            if self.road.traffic != "bi":
                raise InvalidInputError(f"oncoming[{i}]: oncoming vehicles need a two-way ('bi') road")
            if not 1 <= car.lane < self.road.n_lanes:
                raise InvalidInputError(
                    f"oncoming[{i}].lane must lie in [1, {self.road.n_lanes - 1}], got {car.lane}"
                )
        require_range("ego_start_s_m", self.ego_start_s_m, -1e6, 1e6, unit="m")
        require_range("ego_start_d_m", self.ego_start_d_m, -50.0, 50.0, unit="m")
        require_range(
            "ego_start_speed_mps", self.ego_start_speed_mps, 0.0, 70.0, low_inclusive=True, unit="m/s"
        )
        require_range("end_s_m", self.end_s_m, self.ego_start_s_m, 1e6, unit="m")
        require_range("max_duration_s", self.max_duration_s, 0.0, 3600.0, unit="s")
        length = self.road.reference_path.length_m
        # A goal past the path's end, or a hazard wholly off the path, is almost always a typo;
        # the path would be silently extended along its end tangent.
        if self.end_s_m > length + 1e-6:
            raise InvalidInputError(
                f"end_s_m is {self.end_s_m:g} m but the road's reference path ends at {length:g} m; "
                "lengthen the path or move the goal")
        for i, hazard in enumerate(self.hazards):
            rear, front = hazard.s_m - 0.5 * hazard.length_m, hazard.s_m + 0.5 * hazard.length_m
            if rear >= length or front <= 0.0:
                raise InvalidInputError(
                    f"hazards[{i}] spans s = {rear:g} .. {front:g} m, outside the road "
                    f"(0 .. {length:g} m)")

    @property
    def traffic(self) -> str:
        """``"uni"`` or ``"bi"``."""
        return self.road.traffic

    def mirrored(self) -> ScenarioSpec:
        """The scenario mirrored about the ego lane's centre line.

        Path curvature negated and hazards moved to the other side. Only meaningful on a road symmetric
        about ``d = 0``
        (one lane).
        """
        return ScenarioSpec(
            f"{self.name}-mirrored",
            self.road.mirrored(),
            tuple(h.mirrored() for h in self.hazards),
            self.pedestrians,
            self.oncoming,
            self.ego_start_s_m,
            -self.ego_start_d_m,
            self.ego_start_speed_mps,
            self.end_s_m,
            self.max_duration_s,
            self.description,
        )

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description (the layout :mod:`scenarios.io.document` reads and writes)."""

        def ped(p: Pedestrian) -> dict:
            out: dict[str, float | str | None] = {
                "hazard_index": p.hazard_index,
                "emergence_probability": p.emergence_probability,
                "walking_speed_mps": p.walking_speed_mps,
                "gap_m": p.gap_m,
                "radius_m": p.radius_m,
            }
            if p.trigger_tta_s is not None:
                out["trigger_tta_s"] = p.trigger_tta_s
            if p.trigger_distance_m is not None:
                out["trigger_distance_m"] = p.trigger_distance_m
            # The aimed trigger only when used: a tta file stays as earlier builds wrote it.
            if p.trigger != "tta":
                out["trigger"] = p.trigger
                out["aim_fraction"] = p.aim_fraction
            return out

        return {
            "format_version": SCENARIO_FORMAT_VERSION,
            "name": self.name,
            "description": self.description,
            "ego_start_s_m": self.ego_start_s_m,
            "ego_start_d_m": self.ego_start_d_m,
            "ego_start_speed_mps": self.ego_start_speed_mps,
            "end_s_m": self.end_s_m,
            "max_duration_s": self.max_duration_s,
            "road": self.road.to_dict(),
            "hazards": [
                {
                    "s_m": h.s_m,
                    "d_m": h.d_m,
                    "length_m": h.length_m,
                    "width_m": h.width_m,
                    "kind": h.kind,
                    "closeness": h.closeness,
                    "side": h.side,
                }
                for h in self.hazards
            ],
            "pedestrians": [ped(p) for p in self.pedestrians],
            "oncoming": [
                {
                    "s_start_m": c.s_start_m,
                    "lane": c.lane,
                    "speed_mps": c.speed_mps,
                    "length_m": c.length_m,
                    "width_m": c.width_m,
                }
                for c in self.oncoming
            ],
        }


def parse_study_name(name: str) -> tuple[str, str, str]:
    """Split a study scenario name into ``(size, closeness, traffic)``."""
    if name not in STUDY_SCENARIO_NAMES:
        raise InvalidInputError(
            f"unknown study scenario {name!r}; choose one of {list(STUDY_SCENARIO_NAMES)}"
        )
    size, closeness, traffic = name.split("-")
    return size, closeness, traffic


def study_scenario(name: str, emergence_probability: float = 0.3) -> ScenarioSpec:
    """One of the paper's 8 scenarios.

    A straight two-lane street with one parked hazard on the right, a pedestrian hidden in front of it, and
    (two-way only) an oncoming car.

    Parameters
    ----------
    name
        ``f"{size}-{closeness}-{traffic}"``, see :data:`STUDY_SCENARIO_NAMES`.
    emergence_probability
        Probability that the pedestrian walks out (the paper's 0.3).
    """
    size, closeness, traffic = parse_study_name(name)
    road = Road(
        ReferencePath.straight(_STUDY_ROAD_LENGTH_M),
        traffic=traffic,  # type: ignore[arg-type]
        name=f"straight-{traffic}",
    )
    hazard = Hazard.parked(road, _STUDY_HAZARD_S_M, kind=size, closeness=closeness)
    oncoming: tuple[OncomingVehicle, ...] = ()
    if traffic == "bi":
        # Timed to meet the ego near the hazard, so the other lane is visibly not free.
        oncoming = (OncomingVehicle(s_start_m=_STUDY_HAZARD_S_M + 80.0, lane=1, speed_mps=9.0),)
    length, width = HAZARD_SIZES_M[size]
    return ScenarioSpec(
        name=name,
        road=road,
        hazards=(hazard,),
        pedestrians=(Pedestrian(hazard_index=0, emergence_probability=emergence_probability),),
        oncoming=oncoming,
        ego_start_s_m=_STUDY_HAZARD_S_M - _STUDY_APPROACH_M,
        ego_start_speed_mps=10.0,
        end_s_m=hazard.front_s_m + _STUDY_RUN_OUT_M,
        description=(
            f"{size} ({length:g} x {width:g} m) parked {closeness} on the right of a straight "
            f"{'one-way' if traffic == 'uni' else 'two-way'} street"
        ),
    )


# Reading ----------------------------------------------------------------------------------
MAX_PATH_SEGMENTS = 10_000
"""Most reference-path segments a scenario file may hold (a million took minutes to load)."""


class _Reader:
    """Field access on a parsed file that reports the file and the field path on failure.

    It remembers which keys of which table were read, so :meth:`check_unknown` can report every
    key nobody asked for: a typo (``lenght_m``) is an error, not a silently used default.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._seen: dict[int, tuple[dict, str, set[str]]] = {}

    def fail(self, where: str, message: str) -> ScenarioFileError:
        return ScenarioFileError(f"{self.path}: field {where!r}: {message}")

    def get(self, table: Any, key: str, where: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        if not isinstance(table, dict):
            raise self.fail(where, f"expected a table, got {type(table).__name__}")
        self._seen.setdefault(id(table), (table, where, set()))[2].add(key)
        if key not in table:
            if default is ...:
                raise self.fail(f"{where}.{key}".lstrip("."), "missing")
            return default
        value = table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = "/".join(k.__name__ for k in kinds)
            raise self.fail(f"{where}.{key}".lstrip("."), f"expected {names}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(f"{where}.{key}".lstrip("."), f"must be finite, got {value!r}")
        return value

    def check_unknown(self) -> None:
        """Raise for the first key of a read table that no field read (with a close match)."""
        import difflib

        for table, where, known in self._seen.values():
            for key in table:
                if key in known:
                    continue
                close = difflib.get_close_matches(str(key), sorted(known), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {sorted(known)}"
                raise self.fail(f"{where}.{key}".lstrip("."), f"unknown key{hint}")

    def limited_list(self, table: Any, key: str, where: str, limit: int) -> list:
        """A list field of at most ``limit`` entries."""
        items = self.get(table, key, where, list, [])
        if len(items) > limit:
            raise self.fail(f"{where}.{key}".lstrip("."),
                            f"{len(items)} entries; at most {limit} are allowed")
        return items

    @contextmanager
    def building(self, where: str) -> Iterator[None]:
        try:
            yield
        except InvalidInputError as error:
            raise self.fail(where, str(error)) from None


def scenario_from_dict(data: dict, path: str | os.PathLike = "<dict>") -> ScenarioSpec:
    """Build a :class:`ScenarioSpec` from the dictionary :meth:`ScenarioSpec.to_dict` writes.

    Raises :class:`ScenarioFileError` naming ``path`` and the offending field.

    Parameters
    ----------
    data
        The dictionary, as :meth:`ScenarioSpec.to_dict` writes it.
    path
        Where it came from, named in error messages.
    """
    r = _Reader(Path(path))
    version = r.get(data, "format_version", "", int, SCENARIO_FORMAT_VERSION)
    if version != SCENARIO_FORMAT_VERSION:
        raise r.fail(
            "format_version", f"unsupported version {version}; this build reads {SCENARIO_FORMAT_VERSION}"
        )
    road_t = r.get(data, "road", "", dict)
    path_t = r.get(road_t, "reference_path", "road", dict)
    segs = r.get(path_t, "segments", "road.reference_path", list)
    if len(segs) > MAX_PATH_SEGMENTS:
        raise r.fail("road.reference_path.segments",
                     f"{len(segs)} segments; at most {MAX_PATH_SEGMENTS} are allowed")
    segments = []
    for i, seg in enumerate(segs):
        where = f"road.reference_path.segments[{i}]"
        with r.building(where):
            segments.append(
                PathSegment(
                    r.get(seg, "length_m", where, float), r.get(seg, "curvature_1pm", where, float, 0.0)
                )
            )
    start = r.get(path_t, "start_xy_m", "road.reference_path", list, [0.0, 0.0])
    if len(start) != 2 or not all(isinstance(v, (int, float)) for v in start):
        raise r.fail("road.reference_path.start_xy_m", f"expected two numbers, got {start!r}")
    with r.building("road.reference_path"):
        ref = ReferencePath(
            segments,
            (float(start[0]), float(start[1])),
            r.get(path_t, "start_heading_rad", "road.reference_path", float, 0.0),
        )
    with r.building("road"):
        road = Road(
            ref,
            lane_width_m=r.get(road_t, "lane_width_m", "road", float, 3.5),
            n_lanes=r.get(road_t, "n_lanes", "road", int, 2),
            traffic=r.get(road_t, "traffic", "road", str, "uni"),
            speed_limit_mps=r.get(road_t, "speed_limit_mps", "road", float, 11.2),
            curb_width_m=r.get(road_t, "curb_width_m", "road", float, 2.0),
            name=r.get(road_t, "name", "road", str, "road"),
            lane_width_profile=_width_profile(r, road_t),
            parking_areas=_parking_areas(r, road_t),
        )

    def build_list(key: str, make: Callable[[dict, str], Any]) -> tuple:
        # The one road-user limit of every scenario format (CommonRoad's obstacles too).
        items = r.limited_list(data, key, "", FILE_LIMITS.max_objects)
        out = []
        for i, item in enumerate(items):
            where = f"{key}[{i}]"
            with r.building(where):
                out.append(make(item, where))
        return tuple(out)

    hazards = build_list(
        "hazards",
        lambda t, w: Hazard(
            r.get(t, "s_m", w, float),
            r.get(t, "d_m", w, float),
            r.get(t, "length_m", w, float, 5.2),
            r.get(t, "width_m", w, float, 2.0),
            r.get(t, "kind", w, str, "van"),
            r.get(t, "closeness", w, str, "near"),
            r.get(t, "side", w, str, "right"),
        ),
    )
    pedestrians = build_list(
        "pedestrians",
        lambda t, w: Pedestrian(
            r.get(t, "hazard_index", w, int, 0),
            r.get(t, "emergence_probability", w, float, 0.3),
            r.get(t, "walking_speed_mps", w, float, 1.4),
            # Pedestrian()'s 2 s when the file names no trigger; a file that gives only a distance
            # keeps only that one (to_dict omits a None trigger, so this round-trips).
            r.get(t, "trigger_tta_s", w, float, 2.0 if "trigger_distance_m" not in t else None),
            r.get(t, "trigger_distance_m", w, float, None),
            r.get(t, "gap_m", w, float, 0.4),
            r.get(t, "radius_m", w, float, 0.3),
            trigger=r.get(t, "trigger", w, str, "tta"),
            aim_fraction=r.get(t, "aim_fraction", w, float, 0.5),
        ),
    )
    oncoming = build_list(
        "oncoming",
        lambda t, w: OncomingVehicle(
            r.get(t, "s_start_m", w, float),
            r.get(t, "lane", w, int, 1),
            r.get(t, "speed_mps", w, float, 10.0),
            r.get(t, "length_m", w, float, 4.7),
            r.get(t, "width_m", w, float, 1.85),
        ),
    )
    with r.building(""):
        spec = ScenarioSpec(
            name=r.get(data, "name", "", str),
            road=road,
            hazards=hazards,
            pedestrians=pedestrians,
            oncoming=oncoming,
            ego_start_s_m=r.get(data, "ego_start_s_m", "", float, 0.0),
            ego_start_d_m=r.get(data, "ego_start_d_m", "", float, 0.0),
            ego_start_speed_mps=r.get(data, "ego_start_speed_mps", "", float, 10.0),
            end_s_m=r.get(data, "end_s_m", "", float, ref.length_m),
            max_duration_s=r.get(data, "max_duration_s", "", float, 40.0),
            description=r.get(data, "description", "", str, ""),
        )
    r.check_unknown()
    return spec


def _width_profile(r: _Reader, road_t: dict) -> LaneWidthProfile | None:
    """``road.lane_width_profile`` (``s_m`` and ``width_m`` lists), None when the file has none."""
    table = r.get(road_t, "lane_width_profile", "road", dict, None)
    if table is None:
        return None
    where = "road.lane_width_profile"
    s_m = r.get(table, "s_m", where, list)
    width_m = r.get(table, "width_m", where, list)
    if len(s_m) > MAX_WIDTH_KNOTS:
        raise r.fail(f"{where}.s_m", f"{len(s_m)} knots; at most {MAX_WIDTH_KNOTS} are allowed")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in [*s_m, *width_m]):
        raise r.fail(where, "s_m and width_m must be lists of numbers")
    with r.building(where):
        return LaneWidthProfile(tuple(float(v) for v in s_m), tuple(float(v) for v in width_m))


def _parking_areas(r: _Reader, road_t: dict) -> tuple[ParkingArea, ...]:
    """``road.parking_areas``: a list of tables with :class:`ParkingArea`'s fields."""
    items = r.limited_list(road_t, "parking_areas", "road", FILE_LIMITS.max_objects)
    out = []
    for i, item in enumerate(items):
        where = f"road.parking_areas[{i}]"
        if not isinstance(item, dict):
            raise r.fail(where, f"expected a table, got {type(item).__name__}")
        with r.building(where):
            out.append(ParkingArea(
                r.get(item, "s_start_m", where, float), r.get(item, "s_end_m", where, float),
                r.get(item, "d_min_m", where, float), r.get(item, "d_max_m", where, float),
                r.get(item, "side", where, str), r.get(item, "source_id", where, int, 0)))
    return tuple(out)
