"""Lanelet2 maps in: a ``.osm`` map plus a route becomes the project's road (extra ``lanelet2``).

Lanelet2 (the map format of Autoware and many labs) stores lanelets, their bounds, areas such as
parking lots, and regulatory elements, but no traffic and no ego. What the project needs beyond
the map is the route: a :class:`Lanelet2Route` (in Python) or a small sidecar file next to the
map, ``<map>.route.toml`` (:func:`read_route_file`, the layout in ``docs/lanelet2.md``).

* **projection**: the file's WGS84 positions are projected by Lanelet2's own
  ``LocalCartesianProjector`` about the route's ``origin`` (latitude, longitude). A local
  tangent plane keeps lengths and angles true near the origin (a city map spans a few km), which
  the planner's metre-based road frame needs; UTM would scale lengths by its zone's factor
  (0.9996 at the central meridian, up to about 1.001 at the zone's edge) and break at zone
  borders. Positions in the route (``start_xy_m``, ``goal_xy_m``) are metres in that frame.
* **route**: Lanelet2's routing graph for a vehicle under its German traffic rules
  (``lanelet2.routing.RoutingGraph``), the shortest path from the start to the goal lanelet
  *without lane changes*, so the route is a chain of successors and its centre line is one lane.
  A start or goal position picks the lanelets that contain it (the pair with the shortest route).
* **road**: the reference path is :func:`scenarios.centre_line.centre_line_path` of the route's
  joined centre lines (exact when that is already smooth, else within 0.25 m), the lane-width
  profile is measured between the route's bounds (:meth:`LaneWidthProfile.from_bounds`), the
  nominal lane width is the narrowest lanelet's median width; lanelets to the left (sharing a
  bound) add lanes, and one running the other way makes the road two-way. The speed limit is
  the lowest that Lanelet2's traffic rules give along the route.
* **kerbside context**: every area tagged ``subtype=parking`` beside the route becomes a
  :class:`scenarios.ParkingArea` on the road (the road-frame box around its outline).

Not read: regulatory elements other than speed limits (traffic lights, right of way), lanelets
that are two-way themselves (``one_way=no``), lanes of a width other than the ego lane's.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from preempt_base import InvalidInputError, ScenarioFileError
from preempt_base.file_limits import check_xml, read_limited_bytes
from preempt_base.validation import require_range
from scenarios.centre_line import centre_line_path
from scenarios.documents import read_document
from scenarios.kerbside import ParkingArea, Side
from scenarios.lane_width import LaneWidthProfile
from scenarios.road import Road
from scenarios.spec import ScenarioSpec
from vehicle import VehicleParams

if TYPE_CHECKING:  # the optional extra: only for annotations
    from lanelet2.core import ConstLanelet, LaneletMap

__all__ = ["ROUTE_SUFFIX", "Lanelet2Route", "load_lanelet2_road", "load_lanelet2_scenario", "read_route_file",
           "route_file_for"]

ROUTE_SUFFIX = ".route.toml"
"""The sidecar beside a map ``town.osm`` is ``town.route.toml``."""

_INSTALL_HINT = 'Lanelet2 maps need the "lanelet2" extra: pip install "preemptive-planner[lanelet2]"'
_MAX_DEVIATION_M = 0.25
_RELEVANT_D_M = 10.0  # a parking area farther from the road is not kerbside context
_VEHICLE = "midsize-sedan"
_MAX_ROUTE_LANELETS = 500


@dataclass(frozen=True)
class Lanelet2Route:
    """Where on a Lanelet2 map the ego drives: the map frame's origin, start, goal and speed."""

    origin_lat_lon_deg: tuple[float, float]
    """Latitude and longitude of the map frame's origin [deg] (LocalCartesian projection)."""
    start_lanelet: int | None = None
    """Id of the lanelet the route starts on; or give ``start_xy_m``."""
    goal_lanelet: int | None = None
    """Id of the lanelet the route ends on; or give ``goal_xy_m``."""
    start_xy_m: tuple[float, float] | None = None
    """Start position in the map frame [m]: the ego's rear axle; None starts at the route's start."""
    goal_xy_m: tuple[float, float] | None = None
    """Goal position in the map frame [m]; None ends the run at the end of the route."""
    start_speed_mps: float | None = None
    """The ego's speed at the start [m/s]; None starts at the route's speed limit."""
    max_duration_s: float | None = None
    """Longest run [s]; None allows twice the time at half the speed limit plus 10 s."""

    def __post_init__(self) -> None:
        lat, lon = (float(v) for v in self.origin_lat_lon_deg)
        require_range("origin latitude", lat, -90.0, 90.0, low_inclusive=True, unit="deg")
        require_range("origin longitude", lon, -180.0, 180.0, low_inclusive=True, unit="deg")
        object.__setattr__(self, "origin_lat_lon_deg", (lat, lon))
        for end in ("start", "goal"):
            lanelet, xy = getattr(self, f"{end}_lanelet"), getattr(self, f"{end}_xy_m")
            if (lanelet is None) == (xy is None):
                which = "both" if lanelet is not None else "neither"
                raise InvalidInputError(f"a route needs its {end} as either {end}_lanelet (an id) or "
                                        f"{end}_xy_m (a position), not {which}")
            if lanelet is not None and (isinstance(lanelet, bool) or not isinstance(lanelet, int)):
                raise InvalidInputError(f"{end}_lanelet must be an integer lanelet id, got {lanelet!r}")
            if xy is not None:
                if len(xy) != 2 or not all(math.isfinite(float(v)) for v in xy):
                    raise InvalidInputError(f"{end}_xy_m must be two finite numbers [m], got {xy!r}")
                object.__setattr__(self, f"{end}_xy_m", (float(xy[0]), float(xy[1])))
        if self.start_speed_mps is not None:
            require_range("start_speed_mps", self.start_speed_mps, 0.0, 70.0, low_inclusive=True, unit="m/s")
        if self.max_duration_s is not None:
            require_range("max_duration_s", self.max_duration_s, 0.0, 3600.0, unit="s")


def route_file_for(map_path: str | os.PathLike) -> Path:
    """The sidecar route file of a map: ``town.osm`` -> ``town.route.toml`` beside it.

    Parameters
    ----------
    map_path
        The ``.osm`` map.

    Returns
    -------
    pathlib.Path
        Where its route is read from.
    """
    path = Path(map_path)
    return path.with_name(path.stem + ROUTE_SUFFIX)


def read_route_file(path: str | os.PathLike) -> Lanelet2Route:
    """A :class:`Lanelet2Route` from a TOML sidecar (keys: the dataclass's fields; ``origin`` for the origin).

    Parameters
    ----------
    path
        The ``.route.toml`` file.

    Returns
    -------
    Lanelet2Route
        The route it describes.

    Raises
    ------
    ScenarioFileError
        When the file is missing or malformed, has an unknown key, or describes no valid route;
        the message names the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioFileError(f"{path}: no route file; a Lanelet2 map needs one beside it giving origin = "
                                "[lat, lon] and the start and goal (see docs/lanelet2.md)")
    data = read_document(path, "Lanelet2 route file", fmt="toml")
    known = {"origin", "start_lanelet", "goal_lanelet", "start_xy_m", "goal_xy_m", "start_speed_mps",
             "max_duration_s"}
    for key in data:
        if key not in known:
            raise ScenarioFileError(f"{path}: key {key!r}: unknown; allowed: {sorted(known)}")
    origin = data.get("origin")
    if not (isinstance(origin, list) and len(origin) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)):
        raise ScenarioFileError(f"{path}: key 'origin': expected [latitude, longitude] in degrees, "
                                f"got {origin!r}")
    kinds: dict[str, type | tuple[type, ...]] = {
        "start_lanelet": int, "goal_lanelet": int, "start_xy_m": list, "goal_xy_m": list,
        "start_speed_mps": (int, float), "max_duration_s": (int, float)}
    values: dict[str, Any] = {}
    for key, kind in kinds.items():
        if key not in data:
            continue
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            raise ScenarioFileError(f"{path}: key {key!r}: expected {getattr(kind, '__name__', 'a number')}, "
                                    f"got {value!r}")
        values[key] = tuple(value) if isinstance(value, list) else value
    try:
        return Lanelet2Route((float(origin[0]), float(origin[1])), **values)
    except (InvalidInputError, TypeError, ValueError) as error:
        raise ScenarioFileError(f"{path}: {error}") from None


def _require_lanelet2() -> None:
    try:
        import lanelet2  # noqa: F401
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ScenarioFileError(_INSTALL_HINT) from error


def _load_map(path: Path, route: Lanelet2Route) -> LaneletMap:
    """The map, projected about the route's origin; refused before parsing when over a file limit."""
    _require_lanelet2()
    import lanelet2
    from lanelet2.io import Origin
    from lanelet2.projection import LocalCartesianProjector

    check_xml(read_limited_bytes(path, "Lanelet2 map", ScenarioFileError), path, "Lanelet2 map",
              ScenarioFileError)
    projector = LocalCartesianProjector(Origin(*route.origin_lat_lon_deg))
    try:
        lanelet_map = lanelet2.io.load(str(path), projector)
    except RuntimeError as error:
        reason = " ".join(str(error).split())
        raise ScenarioFileError(f"{path}: not a Lanelet2 map Lanelet2 can read: {reason}") from None
    if len(lanelet_map.laneletLayer) == 0:
        raise ScenarioFileError(f"{path}: <osm>: not a Lanelet2 map: it holds no lanelets (no relation "
                                "tagged type=lanelet)")
    return lanelet_map


def _lanelet_at(path: Path, lanelet_map: LaneletMap, end: str, route: Lanelet2Route) -> list[ConstLanelet]:
    """Candidates for the route's start or goal: the lanelet it names, or those containing its position."""
    import lanelet2.geometry
    from lanelet2.core import BasicPoint2d

    lanelet_id = getattr(route, f"{end}_lanelet")
    if lanelet_id is not None:
        if not lanelet_map.laneletLayer.exists(lanelet_id):
            ids = sorted(ll.id for ll in lanelet_map.laneletLayer)
            shown = ", ".join(str(i) for i in ids[:10]) + (", ..." if len(ids) > 10 else "")
            raise ScenarioFileError(f"{path}: {end}_lanelet {lanelet_id}: no such lanelet in the map "
                                    f"(its {len(ids)} lanelets: {shown})")
        return [lanelet_map.laneletLayer[lanelet_id]]
    x, y = getattr(route, f"{end}_xy_m")
    point = BasicPoint2d(x, y)
    found: list[ConstLanelet] = [ll for ll in lanelet_map.laneletLayer if lanelet2.geometry.inside(ll, point)]
    if not found:
        raise ScenarioFileError(f"{path}: {end}_xy_m ({x:g}, {y:g}) m lies on no lanelet of the map")
    return found


def _route(path: Path, lanelet_map: LaneletMap, route: Lanelet2Route) -> list[ConstLanelet]:
    """The lanelets from start to goal along Lanelet2's routing graph, without lane changes."""
    import lanelet2.geometry
    import lanelet2.routing

    graph = lanelet2.routing.RoutingGraph(lanelet_map, _vehicle_rules())
    best: list[ConstLanelet] | None = None
    best_length = math.inf
    starts = _lanelet_at(path, lanelet_map, "start", route)
    goals = _lanelet_at(path, lanelet_map, "goal", route)
    for start in starts:
        for goal in goals:
            found = [start] if start.id == goal.id else graph.shortestPath(start, goal, 0, False)
            if not found:
                continue
            lanelets = list(found)
            length = sum(lanelet2.geometry.length2d(ll) for ll in lanelets)
            if length < best_length:
                best, best_length = lanelets, length
    if best is None:
        names = (f"lanelet {[ll.id for ll in starts]}", f"lanelet {[ll.id for ll in goals]}")
        raise ScenarioFileError(f"{path}: route from {names[0]} to {names[1]}: no route along successors "
                                "(Lanelet2's routing graph for a vehicle, no lane changes)")
    if len(best) > _MAX_ROUTE_LANELETS:
        raise ScenarioFileError(f"{path}: route: {len(best)} lanelets; at most {_MAX_ROUTE_LANELETS} are "
                                "allowed")
    return best


def _xy(line: Any) -> np.ndarray:
    """The 2-D vertices of a Lanelet2 line string, shape (n, 2) [m]."""
    return np.array([[p.x, p.y] for p in line], dtype=float).reshape(-1, 2)


def _left_lanes(lanelet_map: LaneletMap, first: ConstLanelet) -> tuple[int, str]:
    """``(n_lanes, traffic)`` from the lanelets that share a bound to the left of ``first``.

    A neighbour that uses the bound as its right bound in the same direction is a lane the same
    way; one that uses it as its left bound the other way runs against the ego (two-way road).
    """
    # Lanelets by the line strings they use (the layer's findUsages misses a lanelet that uses
    # the string inverted when asked with a constant view of it).
    users: dict[int, list[Any]] = {}
    for ll in lanelet_map.laneletLayer:
        users.setdefault(ll.leftBound.id, []).append(ll)
        users.setdefault(ll.rightBound.id, []).append(ll)
    n_lanes, traffic, current, seen = 1, "uni", first, {first.id}
    while n_lanes < 8:
        bound = current.leftBound
        nxt = None
        for other in users.get(bound.id, []):
            if other.id in seen:
                continue
            if other.rightBound.id == bound.id and other.rightBound.inverted() == bound.inverted():
                nxt = other
            elif other.leftBound.id == bound.id and other.leftBound.inverted() != bound.inverted():
                nxt, traffic = other.invert(), "bi"  # seen in the ego's direction from here on
            if nxt is not None:
                seen.add(other.id)
                break
        if nxt is None:
            break
        n_lanes, current = n_lanes + 1, nxt
    return n_lanes, traffic


def _parking_areas(lanelet_map: LaneletMap, road: Road) -> tuple[ParkingArea, ...]:
    """Every ``subtype=parking`` area beside the road as a road-frame box, in driving order."""
    ref = road.reference_path
    out = []
    for area in lanelet_map.areaLayer:
        attributes = area.attributes
        if "subtype" not in attributes or attributes["subtype"] != "parking":
            continue
        outline = _xy(area.outerBoundPolygon())
        if len(outline) < 3:
            continue
        xy = shapely.get_coordinates(shapely.segmentize(shapely.LinearRing(outline), 0.25))
        s, d = ref.to_frenet(xy[:, 0], xy[:, 1])
        on_road = (s >= 0.0) & (s <= ref.length_m)
        if not np.any(on_road):
            continue
        s, d = s[on_road], d[on_road]
        middle = float(np.median(s))
        right, left = float(road.right_edge_at(middle)), float(road.left_edge_at(middle))
        gap = max(right - float(d.max()), float(d.min()) - left, 0.0)  # 0 when it reaches onto the road
        if gap > _RELEVANT_D_M or float(np.ptp(s)) <= 0.0 or float(np.ptp(d)) <= 0.0:
            continue
        centre = 0.5 * float(d.min() + d.max())
        side: Side = "right" if centre - right <= left - centre else "left"
        out.append(ParkingArea(float(s.min()), float(s.max()), float(d.min()), float(d.max()), side,
                               int(area.id)))
    return tuple(sorted(out, key=lambda a: a.s_start_m))


def _vehicle_rules() -> Any:
    """Lanelet2's traffic rules for a vehicle in Germany (the rules it ships with)."""
    import lanelet2.traffic_rules as traffic_rules

    return traffic_rules.create(traffic_rules.Locations.Germany, traffic_rules.Participants.Vehicle)


def _speed_limit_mps(lanelets: list[ConstLanelet]) -> float:
    """The lowest speed limit Lanelet2's German vehicle rules give along the route [m/s]."""
    rules = _vehicle_rules()
    # Lanelet2's Python binding gives the limit in km/h.
    return min(float(rules.speedLimit(ll).speedLimit) for ll in lanelets) / 3.6


def _road(path: Path, lanelet_map: LaneletMap, lanelets: list[ConstLanelet]) -> Road:
    ids = ", ".join(str(ll.id) for ll in lanelets)
    centre = np.concatenate([_xy(ll.centerline) for ll in lanelets])
    params = VehicleParams.preset(_VEHICLE)
    turning_radius = params.wheelbase_m / math.tan(params.max_steer_rad)
    try:
        ref = centre_line_path(centre, _MAX_DEVIATION_M, max(turning_radius, 1.0)).path
        profile = LaneWidthProfile.from_bounds(ref, [_xy(ll.leftBound) for ll in lanelets],
                                               [_xy(ll.rightBound) for ll in lanelets])
    except InvalidInputError as error:
        raise ScenarioFileError(f"{path}: route lanelets {ids}: the ego cannot follow them: "
                                f"{error}") from None
    # Nominal width: the narrowest lanelet's median width, as for CommonRoad routes.
    medians = []
    for ll in lanelets:
        s, _d = ref.to_frenet(*_xy(ll.centerline).T)
        grid = np.linspace(float(s.min()), float(s.max()), 21)
        medians.append(float(np.median(profile.width_at(grid))))
    lane_width = min(max(min(medians), 1.01), 10.0)
    if profile.is_constant:
        lane_width, profile_or_none = profile.width_m[0], None
    else:
        profile_or_none = profile
    n_lanes, traffic = _left_lanes(lanelet_map, lanelets[0])
    if traffic == "bi" and n_lanes < 2:
        n_lanes = 2
    try:
        road = Road(ref, lane_width_m=lane_width, n_lanes=n_lanes, traffic=traffic,  # type: ignore[arg-type]
                    speed_limit_mps=min(_speed_limit_mps(lanelets), 70.0), name=f"lanelet2-{path.stem}",
                    lane_width_profile=profile_or_none)
        return Road(road.reference_path, road.lane_width_m, road.n_lanes, road.traffic, road.speed_limit_mps,
                    road.curb_width_m, road.name, road.lane_width_profile, _parking_areas(lanelet_map, road))
    except InvalidInputError as error:
        raise ScenarioFileError(f"{path}: route lanelets {ids}: {error}") from None


def load_lanelet2_road(path: str | os.PathLike, route: Lanelet2Route | None = None) -> Road:
    """The road along a route through a Lanelet2 map (see the module docstring).

    Parameters
    ----------
    path
        The ``.osm`` map.
    route
        Start, goal and origin; None reads the sidecar :func:`route_file_for` ``(path)``.

    Returns
    -------
    Road
        The route's road, with its lane-width profile and parking areas.

    Raises
    ------
    ScenarioFileError
        For a file that is not a Lanelet2 map, an unknown lanelet id, a position on no lanelet,
        no route, or a route the ego cannot follow; the message names the file and the element.
    """
    path = Path(path)
    route = read_route_file(route_file_for(path)) if route is None else route
    lanelet_map = _load_map(path, route)
    return _road(path, lanelet_map, _route(path, lanelet_map, route))


def load_lanelet2_scenario(path: str | os.PathLike, route: Lanelet2Route | None = None) -> ScenarioSpec:
    """A scenario on a Lanelet2 map: its road (:func:`load_lanelet2_road`), an ego, no other road users.

    The ego starts at the route's start position (else the start of the route) at the start speed
    (else the speed limit) and the run ends at the goal position (else the end of the route).

    Parameters
    ----------
    path
        The ``.osm`` map.
    route
        As :func:`load_lanelet2_road`.

    Returns
    -------
    ScenarioSpec
        The scenario to drive.

    Raises
    ------
    ScenarioFileError
        As :func:`load_lanelet2_road`, and for a start not before the goal.
    """
    path = Path(path)
    route = read_route_file(route_file_for(path)) if route is None else route
    road = load_lanelet2_road(path, route)
    ref = road.reference_path
    start_s, start_d = 0.0, 0.0
    if route.start_xy_m is not None:
        start_s, start_d = (float(v) for v in ref.to_frenet(*route.start_xy_m))
    end_s = ref.length_m
    if route.goal_xy_m is not None:
        end_s = min(float(ref.to_frenet(*route.goal_xy_m)[0]), ref.length_m)
    if not end_s > start_s:
        raise ScenarioFileError(f"{path}: route: the goal (s = {end_s:.1f} m) is not ahead of the start "
                                f"(s = {start_s:.1f} m)")
    speed = road.speed_limit_mps if route.start_speed_mps is None else route.start_speed_mps
    duration = route.max_duration_s
    if duration is None:
        duration = min(2.0 * (end_s - start_s) / (0.5 * road.speed_limit_mps) + 10.0, 3600.0)
    try:
        return ScenarioSpec(name=path.stem, road=road, ego_start_s_m=start_s, ego_start_d_m=start_d,
                            ego_start_speed_mps=speed, end_s_m=end_s,
                            max_duration_s=duration,
                            description=f"Lanelet2 map {path.name}, route from {route_file_for(path).name}")
    except InvalidInputError as error:
        raise ScenarioFileError(f"{path}: route: {error}") from None
