"""CommonRoad scenarios in and out: read a CommonRoad XML as a project scenario, write one.

Needs the optional extra ``commonroad`` (``pip install "preemptive-planner[commonroad]"``); the
import happens on the first call. Written for commonroad-io 2024.x, the range the extra pins
(its shapes ``commonroad.geometry.shape``, which the drivability checker needs and 2026.1 removed).

Reading (:func:`load_commonroad`, also :func:`scenarios.load_scenario` for ``.xml``):

* **road**: the lanelet the planning problem's initial position lies on (the one heading most
  like the initial orientation), then forward along successors across junctions: the fewest
  lanelets to the goal (a goal lanelet or position on a route lanelet or one beside it in the
  same direction; a goal no route reaches is refused), then on along the straightest successor;
  a goal in time only takes the straightest way. The reference path is
  :func:`scenarios.centre_line.centre_line_path` of the joined centre lines (exact through the
  vertices when that is already smooth, else a smoothing spline within 0.25 m that the ego's
  turning circle can drive); the lane width along the route is measured between the route
  lanelets' bounds (:meth:`scenarios.LaneWidthProfile.from_bounds`, within 1 cm; none when it is
  constant), the nominal width the narrowest lanelet's median width; each lanelet to the left adds a
  lane, and an adjacent left lanelet running the other way makes the road two-way.
* **static obstacles** (parked vehicles and any other static obstacle near the route) become
  hazards: the road-frame box around the obstacle's outline (so a tilted car keeps every
  corner inside its hazard), the side of the road edge it is nearer to, and closeness *near*
  when its road-side flank is on the road, *far* on the curb. The learned generator still flags
  a hazard that fits no trained model as out of distribution. One whose box is larger than a
  hazard may be (standing across the road, a building) stays an obstacle of its own kind.
* **dynamic obstacles** become :class:`~scenarios.ScriptedUser` of their kind of
  :data:`scenarios.ROAD_USER_KINDS` (the obstacle type as it stands), replayed on the file's own
  time grid, set-based predictions as occupancy sets. A vehicle that moves less than 0.5 m over
  the whole file is a parked vehicle (``"parkedVehicle"``): beside the route a hazard like a
  static one.
* **the recorded ego**: a vehicle obstacle whose initial state equals the planning problem's
  initial state (within 0.1 m, 0.05 rad, the same time step) is a recorded or candidate ego
  trajectory kept for criticality studies, not another road user. It is left out of the world
  and of the CommonRoad collision check; its id is kept in ``ignored_obstacle_ids``.
* **planning problem**: the ego starts at its initial state (CommonRoad's KS position is the
  centre of gravity; the ego's reference point is the rear axle ``lr`` behind it), the run
  lasts until the last time step of the goal, and the speed limit is the route's speed sign,
  else the initial speed.

Writing (:func:`save_commonroad`): one lanelet per lane along the reference path, its bounds
following the lane-width profile when the road has one (opposite direction for the left lanes
of a two-way road), hazards as parked vehicles (a rectangle on a
straight stretch, the road-bent outline on a curve), oncoming cars as trajectories, each hidden
pedestrian as the trajectory it walks when it steps out (the ego assumed at its start speed),
and a planning problem from the ego start with the end of the run as its goal.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from preempt_base import InvalidInputError, ScenarioFileError
from preempt_base.atomic import atomic_save
from preempt_base.file_limits import check_xml, read_limited_bytes
from scenarios.centre_line import centre_line_path
from scenarios.lane_width import LaneWidthProfile
from scenarios.objects import HAZARD_SIZES_M, Hazard
from scenarios.road import ReferencePath, Road
from scenarios.road_users import RoadUserKind, road_user_kind
from scenarios.scripted import ScriptedScenarioSpec, ScriptedUser
from scenarios.spec import ScenarioSpec
from vehicle import VehicleParams

if TYPE_CHECKING:  # the optional extra: only for annotations
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad.scenario.scenario import Scenario

__all__ = ["COMMONROAD_VEHICLE", "load_commonroad", "read_commonroad_file", "save_commonroad"]

COMMONROAD_VEHICLE = "bmw-320i"
"""The ego the loader assumes: CommonRoad's vehicle type 2 (BMW 320i), its most common ego."""

_INSTALL_HINT = 'CommonRoad files need the "commonroad" extra: pip install "preemptive-planner[commonroad]"'
_EGO_MATCH_M = 0.1
_EGO_MATCH_RAD = 0.05
_ROUTE_MAX_M = 2000.0
_RELEVANT_D_M = 25.0
_DEFAULT_LIMIT_MPS = 13.9
_PARKED_MOVE_M = 0.5
_MAX_DEVIATION_M = 0.25
_MAX_TIME_STEP_S = 1.0
_HAZARD_MAX_LENGTH_M = 30.0  # Hazard's own limits
_HAZARD_MAX_WIDTH_M = 10.0
_STATIC_FOREVER_S = 1e6
_TOO_BIG = object()


def _require_commonroad() -> None:
    import importlib
    from importlib import metadata

    try:
        installed = metadata.version("commonroad-io")
    except metadata.PackageNotFoundError as error:  # pragma: no cover - depends on the installation
        raise ScenarioFileError(_INSTALL_HINT) from error
    try:
        importlib.import_module("commonroad.geometry.shape")
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ScenarioFileError(f"commonroad-io {installed} is outside the range the 'commonroad' extra "
                                f"pins (>=2024.1,<2026: it has no commonroad.geometry.shape, which the "
                                f"drivability checker needs); {_INSTALL_HINT}") from error


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """commonroad-io prints format notices (e.g. deprecated successor tags) to stdout."""
    previous = logging.root.manager.disable
    logging.disable(logging.WARNING)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        logging.disable(previous)


def read_commonroad_file(path: str | os.PathLike) -> tuple[Scenario, PlanningProblemSet]:
    """``(scenario, planning_problem_set)`` of a CommonRoad file, as commonroad-io reads it.

    Raises
    ------
    ScenarioFileError
        When the file is missing or commonroad-io cannot parse it.
    """
    _require_commonroad()
    from commonroad.common.file_reader import CommonRoadFileReader

    path = Path(path)
    if not path.is_file():
        raise ScenarioFileError(f"{path}: no such CommonRoad file")
    # The limits of every scenario format, checked on the raw bytes before commonroad-io builds
    # objects from them (a 200 MB comment or a million points otherwise takes it minutes).
    check_xml(read_limited_bytes(path, "CommonRoad file", ScenarioFileError), path, "CommonRoad file",
              ScenarioFileError)
    try:
        with _quiet():
            return CommonRoadFileReader(str(path)).open()
    except Exception as error:  # commonroad-io raises parser-specific errors of many kinds
        raise ScenarioFileError(f"{path}: element <commonRoad>: not a readable CommonRoad XML "
                                f"({type(error).__name__}: {error})") from None


def _fail(path: Path, element: str, message: str) -> ScenarioFileError:
    return ScenarioFileError(f"{path}: element {element}: {message}")


MAX_OBSTACLE_SIZE_M = 100.0
"""Largest length, width, diameter or polygon extent of an obstacle's shape [m]: several times a
road train or a long construction site; anything larger is a unit or typing error."""


def _check_shape(shape: Any, path: Path, element: str) -> None:
    """Refuse what the loader does not read: shapes other than rectangles, circles and polygons.

    And sizes that are not finite, not positive or larger than :data:`MAX_OBSTACLE_SIZE_M`.
    """
    name = type(shape).__name__
    if "Group" in name or not any(k in name for k in ("Rect", "Circle", "Polygon")):
        raise _fail(path, element, f"unsupported shape {name} (use a rectangle, circle or polygon)")
    if "Rect" in name:
        sizes = {"length": float(shape.length), "width": float(shape.width)}
    elif "Circle" in name:
        sizes = {"diameter": 2.0 * float(shape.radius)}
    else:
        vertices = np.asarray(shape.vertices, dtype=float)
        extent = np.ptp(vertices, axis=0) if np.isfinite(vertices).all() else np.array([math.nan])
        sizes = {"extent": float(np.max(extent)), "smallest extent": float(np.min(extent))}
        if all(math.isfinite(v) and v > 0.0 for v in sizes.values()):
            # Vertices on one slanted line span both axes but enclose nothing.
            sizes["area root"] = math.sqrt(max(float(shapely.Polygon(vertices).area), 0.0))
    for what, size in sizes.items():
        if not (math.isfinite(size) and 0.0 < size <= MAX_OBSTACLE_SIZE_M):
            raise _fail(path, element, f"{name.lower()} {what} {size:g} m; an obstacle's size must be "
                                       f"finite, > 0 and at most {MAX_OBSTACLE_SIZE_M:g} m")


def _polygon_of(shape: Any, path: Path, element: str) -> shapely.Geometry:
    """A shapely geometry of a commonroad-io shape or occupancy (rectangle, circle, polygon)."""
    shape = getattr(shape, "shape", shape)  # an Occupancy holds its shape
    name = type(shape).__name__
    if "Group" in name:
        raise _fail(path, element, f"unsupported shape {name} (use a rectangle, circle or polygon)")
    geometry = getattr(shape, "shapely_object", None)
    if geometry is None or geometry.is_empty:
        raise _fail(path, element, f"unsupported shape {name}")
    return geometry


def _heading_at(vertices: np.ndarray, xy: np.ndarray) -> float:
    """Heading of a polyline at its vertex nearest to ``xy``."""
    i = int(np.argmin(np.hypot(*(vertices - xy).T)))
    i = min(i, len(vertices) - 2)
    d = vertices[i + 1] - vertices[i]
    return math.atan2(d[1], d[0])


def _goal_shapes(planning_problem: Any) -> list[shapely.Geometry]:
    out = []
    for state in planning_problem.goal.state_list:
        position = getattr(state, "position", None)
        if position is None:
            continue
        geometry = getattr(position, "shapely_object", None)
        if geometry is None and hasattr(position, "shapes"):
            geometry = shapely.union_all([s.shapely_object for s in position.shapes])
        if geometry is not None:
            out.append(geometry)
    return out


def _same_direction_neighbours(network: Any, lid: int) -> list[int]:
    """``lid`` and every lanelet beside it driving the same way (left and right)."""
    out, queue = [lid], [lid]
    while queue:
        ll = network.find_lanelet_by_id(queue.pop())
        for nxt, same in ((ll.adj_left, ll.adj_left_same_direction),
                          (ll.adj_right, ll.adj_right_same_direction)):
            if nxt is not None and same and nxt not in out and network.find_lanelet_by_id(nxt) is not None:
                out.append(nxt)
                queue.append(nxt)
    return out


def _route(network: Any, start_id: int, goal_ids: set[int], goal_shapes: list[shapely.Geometry]
           ) -> list[int] | None:
    """Lanelet ids from ``start_id`` forward along successors (see the module docstring).

    None when the planning problem has a goal position or goal lanelets that no chain of
    successors reaches (nor a lanelet beside one, in the same direction: the goal may lie in
    another lane of the route's road).
    """

    def reaches_goal(lid: int) -> bool:
        for near in _same_direction_neighbours(network, lid):
            if near in goal_ids:
                return True
            poly = network.find_lanelet_by_id(near).polygon.shapely_object
            if any(poly.intersects(g) for g in goal_shapes):
                return True
        return False

    # Breadth-first search for the fewest lanelets to the goal.
    parent: dict[int, int | None] = {start_id: None}
    queue, found = [start_id], None
    while queue and (goal_ids or goal_shapes):
        lid = queue.pop(0)
        if reaches_goal(lid):
            found = lid
            break
        for nxt in network.find_lanelet_by_id(lid).successor or []:
            if nxt not in parent and network.find_lanelet_by_id(nxt) is not None:
                parent[nxt] = lid
                queue.append(nxt)
    route: list[int] = []
    if found is not None:
        node: int | None = found
        while node is not None:
            route.append(node)
            node = parent[node]
        route.reverse()
    elif goal_ids or goal_shapes:
        return None
    else:
        route = [start_id]  # a goal in time only: the straightest way on
    # Continue past the goal (the run may last longer) along the straightest successors.
    length = sum(float(network.find_lanelet_by_id(lid).distance[-1]) for lid in route)
    while length < _ROUTE_MAX_M:
        last = network.find_lanelet_by_id(route[-1])
        options = [s for s in (last.successor or []) if s not in route
                   and network.find_lanelet_by_id(s) is not None]
        if not options:
            break
        end_h = _heading_at(last.center_vertices, last.center_vertices[-1])

        def turn(lid: int, end_h: float = end_h) -> float:
            v = network.find_lanelet_by_id(lid).center_vertices
            h = math.atan2(v[-1, 1] - v[0, 1], v[-1, 0] - v[0, 0])
            return abs((h - end_h + math.pi) % (2 * math.pi) - math.pi)

        nxt = min(options, key=turn)
        route.append(nxt)
        length += float(network.find_lanelet_by_id(nxt).distance[-1])
    return route


def _is_vehicle(obstacle_type: Any) -> bool:
    """A vehicle (or a cyclist): what a recorded ego trajectory may be stored as."""
    info = road_user_kind(obstacle_type.value)
    return info.is_vehicle or info.name == RoadUserKind.BICYCLE


def _speed_limit(network: Any, route: list[int], fallback: float) -> float:
    limits = []
    for lid in route:
        for sign_id in network.find_lanelet_by_id(lid).traffic_signs or []:
            sign = network.find_traffic_sign_by_id(sign_id)
            for element in getattr(sign, "traffic_sign_elements", []):
                if "max" in str(getattr(element, "traffic_sign_element_id", "")).lower() or \
                        str(getattr(getattr(element, "traffic_sign_element_id", None), "value", "")) == "274":
                    with contextlib.suppress(ValueError, IndexError, TypeError):
                        limits.append(float(element.additional_values[0]))
    return min(limits) if limits else fallback


def load_commonroad(path: str | os.PathLike, vehicle_preset: str = COMMONROAD_VEHICLE
                    ) -> ScriptedScenarioSpec:
    """Read a CommonRoad XML as a :class:`~scenarios.ScriptedScenarioSpec` (see the module docstring).

    Parameters
    ----------
    path
        The ``.xml`` file.
    vehicle_preset
        The ego (a :meth:`vehicle.VehicleParams.preset` name); its ``lr`` places the rear axle
        behind the file's initial position.

    Raises
    ------
    ScenarioFileError
        For a file commonroad-io cannot read, no planning problem, an initial position on no
        lanelet, a route the path cannot follow, or an unsupported obstacle shape; the message
        names the file and the element.
    """
    path = Path(path)
    scenario, problems = read_commonroad_file(path)
    problem_dict = getattr(problems, "planning_problem_dict", {}) or {}
    if not problem_dict:
        raise _fail(path, "<planningProblem>", "the file has no planning problem")
    pp_id = sorted(problem_dict)[0]
    pp = problem_dict[pp_id]
    where_pp = f"<planningProblem id={pp_id}>"
    init = pp.initial_state
    pos = np.asarray(init.position, dtype=float).reshape(2)
    theta = float(init.orientation)
    speed0 = float(getattr(init, "velocity", 0.0))
    t0_step = int(init.time_step)
    dt = float(scenario.dt)
    network = scenario.lanelet_network
    with _quiet():
        candidates = network.find_lanelet_by_position([pos])[0]
    if not candidates:
        raise _fail(path, f"{where_pp} <initialState>",
                    f"position ({pos[0]:g}, {pos[1]:g}) lies on no lanelet; the ego has no road to follow")

    def misalignment(lid: int) -> float:
        h = _heading_at(network.find_lanelet_by_id(lid).center_vertices, pos)
        return abs((h - theta + math.pi) % (2 * math.pi) - math.pi)

    start_id = min(candidates, key=misalignment)
    goal_ids = {lid for ids in (pp.goal.lanelets_of_goal_position or {}).values() for lid in ids}
    if not (math.isfinite(dt) and 0.0 < dt <= _MAX_TIME_STEP_S):
        raise _fail(path, "<commonRoad timeStepSize>",
                    f"time-step size {dt!r} s cannot be resampled onto the control grid; it must lie in "
                    f"(0, {_MAX_TIME_STEP_S:g}] s")
    goal_shapes = _goal_shapes(pp)
    route = _route(network, start_id, goal_ids, goal_shapes)
    if route is None:
        target = (f"goal lanelets {sorted(goal_ids)}" if goal_ids else "the goal position")
        raise _fail(path, f"{where_pp} <goalState>",
                    f"no route to the goal: no chain of lanelet successors from lanelet {start_id} reaches "
                    f"{target}")
    lanelets = [network.find_lanelet_by_id(lid) for lid in route]
    centre = np.concatenate([ll.center_vertices for ll in lanelets])
    params = VehicleParams.preset(vehicle_preset)
    turning_radius = params.wheelbase_m / math.tan(params.max_steer_rad)
    try:
        ref = centre_line_path(centre, _MAX_DEVIATION_M, max(turning_radius, 1.0)).path
    except InvalidInputError as error:
        ids = ", ".join(str(lid) for lid in route)
        raise _fail(path, f"<lanelet> route {ids}", f"the ego cannot follow it: {error}") from None
    # The nominal lane width (lane centres, hazard sides): the narrowest lanelet of the route
    # (each lanelet's median width, so that a tapered end does not narrow it); the edges follow
    # the width measured along the route between the lanelets' bounds.
    lane_width = min(float(np.median(np.hypot(*(ll.left_vertices - ll.right_vertices).T)))
                     for ll in lanelets)
    try:
        profile: LaneWidthProfile | None = LaneWidthProfile.from_bounds(
            ref, [ll.left_vertices for ll in lanelets], [ll.right_vertices for ll in lanelets])
    except InvalidInputError as error:
        ids = ", ".join(str(lid) for lid in route)
        raise _fail(path, f"<lanelet> route {ids}", f"its bounds give no lane width: {error}") from None
    if profile is not None and profile.is_constant:
        profile = None  # one width along the route (within 1 cm): the road exactly as without profiles
    # Lanes to the left of the ego: an opposite-direction lanelet's own right is the ego's left.
    n_lanes, traffic, ll, same = 1, "uni", lanelets[0], True
    seen = {ll.lanelet_id}
    while n_lanes < 8:
        nxt_id = ll.adj_left if same else ll.adj_right
        if nxt_id is None or nxt_id in seen:
            break
        flips = not (ll.adj_left_same_direction if same else ll.adj_right_same_direction)
        nxt = network.find_lanelet_by_id(nxt_id)
        if nxt is None:
            break
        same = same != flips
        if not same:
            traffic = "bi"
        seen.add(nxt_id)
        n_lanes += 1
        ll = nxt
    if traffic == "uni":
        # A route lanelet further on may have an opposite neighbour although the first has none.
        for ll in lanelets:
            if ll.adj_left is not None and not ll.adj_left_same_direction:
                traffic, n_lanes = "bi", max(n_lanes, 2)
                break
    limit = _speed_limit(network, route, speed0 if speed0 > 0.5 else _DEFAULT_LIMIT_MPS)
    try:
        road = Road(ref, lane_width_m=min(max(lane_width, 1.0), 10.0), n_lanes=n_lanes,
                    traffic=traffic, speed_limit_mps=min(limit, 70.0),  # type: ignore[arg-type]
                    name=f"commonroad-{path.stem}", lane_width_profile=profile)
    except InvalidInputError as error:
        raise _fail(path, "<lanelet>", str(error)) from None

    rear = pos - params.lr_m * np.array([math.cos(theta), math.sin(theta)])
    s0, d0 = ref.to_frenet(float(rear[0]), float(rear[1]))

    hazards: list[Hazard] = []
    static_users: list[ScriptedUser] = []
    for obstacle in scenario.static_obstacles:
        if obstacle.obstacle_type.value == "roadBoundary":
            continue
        element = f"<staticObstacle id={obstacle.obstacle_id}>"
        length, width, outline = _shape_size(obstacle.obstacle_shape, path, element)
        geometry = _polygon_of(obstacle.occupancy_at_time(int(obstacle.initial_state.time_step)), path,
                               element)
        hazard = _hazard_from(road, geometry, obstacle.obstacle_type.value)
        if hazard is _TOO_BIG:
            # Standing across the road, or larger than a parked vehicle: an obstacle with its
            # footprint for the whole run, of its own kind.
            st = obstacle.initial_state
            xy = np.asarray(st.position, dtype=float).reshape(2)
            static_users.append(ScriptedUser(
                road_user_kind(obstacle.obstacle_type.value).name, int(obstacle.obstacle_id),
                np.array([0.0, _STATIC_FOREVER_S]), np.array([xy, xy]),
                np.full(2, float(getattr(st, "orientation", 0.0) or 0.0)), np.zeros(2), length, width,
                outline))
        elif isinstance(hazard, Hazard):
            hazards.append(hazard)

    ignored, users = [], static_users
    for obstacle in scenario.dynamic_obstacles:
        element = f"<dynamicObstacle id={obstacle.obstacle_id}>"
        st0 = obstacle.initial_state
        p0 = np.asarray(st0.position, dtype=float).reshape(2)
        h_err = abs((float(st0.orientation) - theta + math.pi) % (2 * math.pi) - math.pi)
        if (_is_vehicle(obstacle.obstacle_type) and int(st0.time_step) == t0_step
                and float(np.hypot(*(p0 - pos))) <= _EGO_MATCH_M and h_err <= _EGO_MATCH_RAD):
            ignored.append(int(obstacle.obstacle_id))
            continue
        user = _scripted_user(obstacle, t0_step, dt, path, element)
        if user.kind == RoadUserKind.PARKED_VEHICLE:
            # A recorded vehicle that never moves is parked: beside the route, a hazard.
            body = user.body(float(user.xy_m[0, 0]), float(user.xy_m[0, 1]), float(user.heading_rad[0]))
            hazard = _hazard_from(road, body, RoadUserKind.PARKED_VEHICLE.value)
            if isinstance(hazard, Hazard):
                hazards.append(hazard)
                continue
        users.append(user)
    hazards.sort(key=lambda h: h.s_m)

    goal_steps = [s.time_step for s in pp.goal.state_list if getattr(s, "time_step", None) is not None]
    last_step = max((int(getattr(ts, "end", ts)) for ts in goal_steps), default=t0_step + round(20.0 / dt))
    duration = max((last_step - t0_step) * dt, dt)
    tags = ", ".join(sorted(str(getattr(t, "value", t)) for t in (getattr(scenario, "tags", None) or [])))
    try:
        return ScriptedScenarioSpec(
            name=path.stem, road=road, hazards=tuple(hazards), ego_start_s_m=float(s0),
            ego_start_d_m=float(d0), ego_start_speed_mps=min(max(speed0, 0.0), 70.0),
            end_s_m=max(ref.length_m, float(s0)), max_duration_s=duration,
            description=f"CommonRoad {scenario.scenario_id} ({path.name}){'; tags: ' + tags if tags else ''}",
            scripted_users=tuple(users), time_step_s=dt, source_path=str(path),
            ignored_obstacle_ids=tuple(ignored), planning_problem_id=int(pp_id),
            ego_start_heading_rad=theta, vehicle_preset=vehicle_preset,
        )
    except InvalidInputError as error:
        raise _fail(path, where_pp, str(error)) from None


def _hazard_from(road: Road, geometry: shapely.Geometry, obstacle_type: str) -> Hazard | object | None:
    """The road-frame box around an obstacle's outline as a hazard.

    None when it is far from the route; ``_TOO_BIG`` when the box is larger than a hazard may be
    (a vehicle standing across the road, a building).
    """
    path = road.reference_path
    outline = shapely.segmentize(geometry.exterior if hasattr(geometry, "exterior") else geometry, 0.25)
    xy = shapely.get_coordinates(outline)
    s, d = path.to_frenet(xy[:, 0], xy[:, 1])
    if s.max() < -50.0 or s.min() > path.length_m + 50.0 or np.abs(d).min() > _RELEVANT_D_M:
        return None
    length, width = float(np.ptp(s)), float(np.ptp(d))
    if length > _HAZARD_MAX_LENGTH_M or width > _HAZARD_MAX_WIDTH_M:
        return _TOO_BIG
    sc, dc = 0.5 * float(s.min() + s.max()), 0.5 * float(d.min() + d.max())
    side = "right" if dc - road.right_edge_d_m <= road.left_edge_d_m - dc else "left"
    kind = obstacle_type
    for name, (hl, hw) in HAZARD_SIZES_M.items():
        if abs(length - hl) < 0.05 and abs(width - hw) < 0.05:
            kind = name  # a study kind keeps its name through a round trip
    # Closeness the way perception reads it: near when the road-side flank is on the road.
    return Hazard.observed(road, sc, dc, max(length, 1e-3), max(width, 1e-3), side, kind)


def _step_of(time_step: Any) -> int:
    """The (first) step of an integer or interval time step."""
    return int(getattr(time_step, "start", time_step) or 0)


def _shape_size(shape: Any, path: Path, element: str) -> tuple[float, float, str]:
    """``(length, width, "circle" or "rectangle")`` of an obstacle's shape [m], both positive."""
    _check_shape(shape, path, element)
    name = type(shape).__name__
    if hasattr(shape, "radius"):
        length = width = 2.0 * float(shape.radius)
        outline = "circle"
    elif hasattr(shape, "length") and hasattr(shape, "width"):
        length, width, outline = float(shape.length), float(shape.width), "rectangle"
    elif hasattr(shape, "vertices"):
        v = np.asarray(shape.vertices, dtype=float)
        length, width, outline = float(np.ptp(v[:, 0])), float(np.ptp(v[:, 1])), "rectangle"
    else:
        raise _fail(path, element, f"unsupported shape {name} (use a rectangle, circle or polygon)")
    if not (math.isfinite(length) and math.isfinite(width) and length > 0.0 and width > 0.0):
        raise _fail(path, f"{element} <shape>", f"a road user needs a positive size; its {name} is "
                                                f"{length:g} m x {width:g} m")
    return length, width, outline


def _scripted_user(obstacle: Any, t0_step: int, dt: float, path: Path, element: str) -> ScriptedUser:
    """A dynamic obstacle as a :class:`ScriptedUser` of its table kind.

    A vehicle whose recorded positions all stay within ``_PARKED_MOVE_M`` of its first one is
    given the kind ``"parkedVehicle"``.
    """
    length, width, outline = _shape_size(obstacle.obstacle_shape, path, element)
    states = [obstacle.initial_state]
    occ_t: list[float] = []
    occ_xy: list[np.ndarray] = []
    prediction = obstacle.prediction
    if prediction is not None and hasattr(prediction, "trajectory"):
        first = _step_of(obstacle.initial_state.time_step)
        states += [s for s in prediction.trajectory.state_list if _step_of(s.time_step) > first]
        steps = np.array([_step_of(s.time_step) for s in states])
        gaps = np.flatnonzero(np.diff(steps) != 1)
        if gaps.size:
            i = int(gaps[0])
            raise _fail(path, f"{element} <trajectory>",
                        f"the trajectory jumps from time step {steps[i]} to {steps[i + 1]}; a recorded road "
                        f"user needs a state at every time step (missing or repeated steps)")
    elif prediction is not None and hasattr(prediction, "occupancy_set"):
        for occupancy in sorted(prediction.occupancy_set, key=lambda o: _step_of(o.time_step)):
            step = _step_of(occupancy.time_step)
            geometry = _polygon_of(occupancy, path, f"{element} <occupancy time {step}>")
            if geometry.geom_type != "Polygon":
                geometry = geometry.convex_hull
            occ_t.append((step - t0_step) * dt)
            occ_xy.append(np.asarray(geometry.exterior.coords)[:-1])
    times = np.array([(_step_of(s.time_step) - t0_step) * dt for s in states])
    xy = np.array([np.asarray(s.position, dtype=float).reshape(2) for s in states])
    heading = np.array([float(getattr(s, "orientation", 0.0) or 0.0) for s in states])
    speed = np.array([float(getattr(s, "velocity", 0.0) or 0.0) for s in states])
    info = road_user_kind(obstacle.obstacle_type.value)
    kind = info.name
    if info.is_vehicle and not occ_t and float(np.hypot(*(xy - xy[0]).T).max()) < _PARKED_MOVE_M:
        kind = RoadUserKind.PARKED_VEHICLE.value
    try:
        return ScriptedUser(kind, int(obstacle.obstacle_id), times, xy, heading, speed, length, width,
                            outline, np.array(occ_t), tuple(occ_xy))
    except InvalidInputError as error:
        raise _fail(path, element, str(error)) from None


# Writing ----------------------------------------------------------------------------------
def _sample_path(road: Road, lane: int, half_widths: float, step_m: float = 1.0) -> np.ndarray:
    """Points along lane ``lane``'s centre moved ``half_widths`` half lane widths to the left.

    Segment ends plus every ``step_m`` on arcs, and the lane-width profile's knots (where the
    lane's bounds bend).
    """
    path = road.reference_path
    s_pts = [0.0]
    s = 0.0
    for seg in path.segments:
        n = 1 if seg.curvature_1pm == 0.0 else max(2, math.ceil(seg.length_m / step_m))
        s_pts += list(s + seg.length_m * np.arange(1, n + 1) / n)
        s += seg.length_m
    s_arr = np.array(s_pts)
    if road.lane_width_profile is not None:
        s_arr = np.union1d(s_arr, road.width_knots(0.0, path.length_m))
    w = road.lane_width_at(s_arr)
    # lane * w + k * 0.5 * w: without a profile the floats the writer always wrote.
    x, y = path.to_cartesian(s_arr, lane * w + half_widths * 0.5 * w if half_widths else lane * w)
    return np.column_stack([x, y])


def save_commonroad(spec: ScenarioSpec, path: str | os.PathLike, dt_s: float = 0.1,
                    vehicle_preset: str = COMMONROAD_VEHICLE) -> Path:
    """Write a project scenario as a CommonRoad XML (see the module docstring); returns the path.

    Parameters
    ----------
    spec
        Any project scenario.
    path
        Target ``.xml`` file (written atomically).
    dt_s
        Time-step size of the file [s].
    vehicle_preset
        The ego whose centre of gravity is the planning problem's initial position.
    """
    _require_commonroad()
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import FileFormat, Interval
    from commonroad.geometry.shape import Circle, Polygon, Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState, PMState
    from commonroad.scenario.trajectory import Trajectory

    path = Path(path)
    if path.suffix.lower() != ".xml":
        raise InvalidInputError(f"a CommonRoad file must end in .xml, got {path.name!r}")
    road = spec.road
    ref = road.reference_path
    w = road.lane_width_m
    scenario = Scenario(dt_s, ScenarioID(country_id="ZAM", map_name="Preempt", map_id=1))
    network = LaneletNetwork()
    ids = list(range(1, road.n_lanes + 1))
    for lane in range(road.n_lanes):
        right = _sample_path(road, lane, -1.0)
        left = _sample_path(road, lane, 1.0)
        centre = _sample_path(road, lane, 0.0)
        opposite = road.traffic == "bi" and lane > 0
        if opposite:  # drives the other way: its own right is the path's left
            right, left, centre = left[::-1], right[::-1], centre[::-1]
        adj_left = adj_right = None
        same_left = same_right = None
        if lane + 1 < road.n_lanes:
            adj_left = ids[lane + 1] if not opposite else None
            same_left = True if not opposite else None
            if opposite:
                adj_right, same_right = ids[lane + 1], True
            elif road.traffic == "bi" and lane == 0:
                same_left = False
        if lane > 0:
            if opposite:
                if lane == 1:
                    adj_left, same_left = ids[0], False
                else:
                    adj_left, same_left = ids[lane - 1], True
            else:
                adj_right, same_right = ids[lane - 1], True
        network.add_lanelet(Lanelet(left, centre, right, ids[lane], adjacent_left=adj_left,
                                    adjacent_left_same_direction=same_left, adjacent_right=adj_right,
                                    adjacent_right_same_direction=same_right,
                                    lanelet_type={LaneletType.URBAN}))
    scenario.add_objects(network)
    next_id = 100

    for h in spec.hazards:
        heading = float(ref.heading(h.s_m))
        x, y = ref.to_cartesian(h.s_m, h.d_m)
        bends = any(seg.curvature_1pm != 0.0 for seg in _segments_over(ref, h.rear_s_m, h.front_s_m))
        if bends:
            poly = h.footprint(road)
            xy = np.asarray(poly.exterior.coords)[:-1]
            shape: Any = Polygon(xy - np.array([float(x), float(y)]))
            orientation = 0.0
        else:
            shape = Rectangle(length=h.length_m, width=h.width_m)
            orientation = heading
        scenario.add_objects(StaticObstacle(next_id, ObstacleType.PARKED_VEHICLE, shape,
                                            InitialState(time_step=0, position=np.array([float(x), float(y)]),
                                                         orientation=orientation, velocity=0.0)))
        next_id += 1

    n_steps = max(1, round(spec.max_duration_s / dt_s))
    for car in spec.oncoming:
        d = road.lane_center_d_m(car.lane)
        states = []
        for k in range(n_steps + 1):
            s = car.s_at(k * dt_s)
            cx, cy = ref.to_cartesian(s, d)
            states.append((k, float(cx), float(cy), float(ref.heading(s)) + math.pi, car.speed_mps))
        scenario.add_objects(_dynamic(DynamicObstacle, ObstacleType.CAR, next_id,
                                      Rectangle(length=car.length_m, width=car.width_m), states,
                                      InitialState, PMState, Trajectory, TrajectoryPrediction, CustomState))
        next_id += 1

    for ped in spec.pedestrians:
        hazard = spec.hazards[ped.hazard_index]
        s_p, d_p = ped.start_position(hazard)
        v0 = max(spec.ego_start_speed_mps, 0.1)
        lead = ped.trigger_tta_s * v0 if ped.trigger_tta_s is not None else 0.0
        if ped.trigger_distance_m is not None:
            lead = max(lead, ped.trigger_distance_m)
        # The ego at its start speed: its front bumper reaches the trigger point at t_go.
        front0 = spec.ego_start_s_m + VehicleParams.preset(vehicle_preset).body_front_m
        t_go = max((s_p - ped.radius_m - lead - front0) / v0, 0.0)
        direction = hazard.sign
        states = []
        for k in range(n_steps + 1):
            t = k * dt_s
            walking = max(t - t_go, 0.0)
            d = d_p + direction * ped.walking_speed_mps * walking
            px, py = ref.to_cartesian(s_p, d)
            heading = float(ref.heading(s_p)) + direction * 0.5 * math.pi
            states.append((k, float(px), float(py), heading, ped.walking_speed_mps if t > t_go else 0.0))
        scenario.add_objects(_dynamic(DynamicObstacle, ObstacleType.PEDESTRIAN, next_id,
                                      Circle(ped.radius_m), states,
                                      InitialState, PMState, Trajectory, TrajectoryPrediction, CustomState))
        next_id += 1

    params = VehicleParams.preset(vehicle_preset)
    heading0 = float(ref.heading(spec.ego_start_s_m))
    rx, ry = ref.to_cartesian(spec.ego_start_s_m, spec.ego_start_d_m)
    cog = np.array([float(rx), float(ry)]) + params.lr_m * np.array([math.cos(heading0), math.sin(heading0)])
    initial = InitialState(time_step=0, position=cog, orientation=heading0,
                           velocity=spec.ego_start_speed_mps, yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    gx, gy = ref.to_cartesian(spec.end_s_m, 0.0)
    goal_shape = Rectangle(length=10.0, width=w, center=np.array([float(gx), float(gy)]),
                           orientation=float(ref.heading(spec.end_s_m)))
    goal = GoalRegion([CustomState(time_step=Interval(0, n_steps), position=goal_shape)])
    problems = PlanningProblemSet([PlanningProblem(next_id, initial, goal)])
    writer = CommonRoadFileWriter(scenario, problems, author="preemptive-planner", affiliation="",
                                  source=f"preemptive-planner scenario {spec.name}", tags=set(),
                                  file_format=FileFormat.XML)

    def write(tmp: Path) -> None:
        with _quiet():
            writer.write_to_file(str(tmp), OverwriteExistingFile.ALWAYS)

    return atomic_save(path, write)


def _segments_over(ref: ReferencePath, s_lo: float, s_hi: float) -> list[Any]:
    out, s = [], 0.0
    for seg in ref.segments:
        if s < s_hi and s + seg.length_m > s_lo:
            out.append(seg)
        s += seg.length_m
    return out


def _dynamic(dynamic_cls: Any, obstacle_type: Any, obstacle_id: int, shape: Any,
             states: list[tuple[int, float, float, float, float]], initial_cls: Any, state_cls: Any,
             trajectory_cls: Any, prediction_cls: Any, custom_cls: Any) -> Any:
    k0, x0, y0, h0, v0 = states[0]
    initial = initial_cls(time_step=k0, position=np.array([x0, y0]), orientation=h0, velocity=v0,
                          acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    rest = [custom_cls(time_step=k, position=np.array([x, y]), orientation=h, velocity=v)
            for k, x, y, h, v in states[1:]]
    prediction = prediction_cls(trajectory_cls(k0 + 1, rest), shape) if rest else None
    return dynamic_cls(obstacle_id, obstacle_type, shape, initial, prediction)
