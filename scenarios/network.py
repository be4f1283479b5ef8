"""A road network of streets: the world the route tier (:mod:`planner.route`) plans through.

A :class:`RoadNetwork` is a directed ``networkx`` graph. Nodes are intersections (milestones)
with world positions; every street joins two nodes with either a straight line or a circular
arc of constant curvature, and carries its lane layout, traffic direction, speed limit and the
hazards parked along it. A two-way (``"bi"``) street is an edge in both directions; a one-way
(``"uni"``) street only from its ``from`` node to its ``to`` node.

:func:`planner.plan_route` returns the shortest plan (Dijkstra on street length) as a
``Route`` of :class:`RouteSegment` objects, each handing the mid-level what it needs: the
road type and limits, the reference path of the ego's lane and the hazards along it, all in the
road frame of that segment (``s`` along the travel direction, ``d`` positive left, ``d = 0`` on
the centre line of the ego's right-hand lane).

Network file format (JSON or TOML, see :func:`load_network`)::

    format = "preemptive-planner/road-network"
    version = 1
    [nodes]                       # name = [x_m, y_m], world frame (x east, y north)
    A = [0.0, 0.0]
    B = [120.0, 0.0]
    [[streets]]
    name = "Main Street"          # optional, defaults to "FROM-TO"
    from = "A"
    to = "B"
    curvature_1pm = 0.0           # signed curvature of the street's centre line, + = left turn
    traffic = "bi"                # "bi" (two-way) or "uni" (one-way, FROM -> TO)
    lanes = 2                     # total lanes (a two-way street splits them per direction)
    lane_width_m = 3.5
    speed_limit_mps = 13.9
    [[streets.hazards]]           # parked vehicles, position along FROM -> TO
    s_m = 40.0
    kind = "van"                  # "van" (5.2 x 2.0 m) or "truck" (9.0 x 2.5 m)
    closeness = "near"            # "near" (about 10 % of its width on the lane) or "far" (on the curb)
    side = "right"                # side of the street seen in the FROM -> TO direction
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, cast

import networkx as nx
import numpy as np

from preempt_base import InvalidInputError, ScenarioFileError
from scenarios.documents import read_document
from scenarios.objects import FAR_GAP_M, HAZARD_SIZES_M, NEAR_FRACTION_ON_LANE, Closeness, Hazard
from scenarios.road import ReferencePath, Road, Traffic

__all__ = [
    "NetworkHazard",
    "RoadNetwork",
    "RouteSegment",
    "Street",
    "default_network",
    "load_network",
]

NETWORK_FORMAT = "preemptive-planner/road-network"
NETWORK_VERSION = 1

"""Footprint (length, width) of each parked-hazard kind [m]."""



@dataclass(frozen=True)
class NetworkHazard:
    """A parked vehicle along a street, in the street's own FROM -> TO frame."""

    s_m: float
    """Position of the hazard's centre along the street's centre line [m]."""
    kind: str
    """``"van"`` or ``"truck"`` (fixes the footprint, :data:`HAZARD_SIZES_M`)."""
    closeness: Closeness
    """``"near"`` (about 10 % of its width on the lane) or ``"far"`` (clearly on the curb)."""
    side: str
    """``"right"`` or ``"left"`` of the street seen in the FROM -> TO direction."""

    def __post_init__(self) -> None:
        if self.kind not in HAZARD_SIZES_M:
            raise InvalidInputError(f"hazard kind must be one of {sorted(HAZARD_SIZES_M)}, "
                                    f"got {self.kind!r}")
        if self.closeness not in ("near", "far"):
            raise InvalidInputError(f"hazard closeness must be 'near' or 'far', got {self.closeness!r}")
        if self.side not in ("right", "left"):
            raise InvalidInputError(f"hazard side must be 'right' or 'left', got {self.side!r}")
        if not math.isfinite(self.s_m) or self.s_m < 0:
            raise InvalidInputError(f"hazard s_m must be a finite non-negative number, got {self.s_m!r}")

    @property
    def length_m(self) -> float:
        """Footprint length [m]."""
        return HAZARD_SIZES_M[self.kind][0]

    @property
    def width_m(self) -> float:
        """Footprint width [m]."""
        return HAZARD_SIZES_M[self.kind][1]


@dataclass(frozen=True)
class Street:
    """One street of the network (both directions of a two-way street)."""

    name: str
    """Label for reports."""
    start: str
    """Node the street starts at (its FROM node)."""
    end: str
    """Node the street ends at (its TO node)."""
    start_xy_m: tuple[float, float]
    """World position of the start node [m]."""
    end_xy_m: tuple[float, float]
    """World position of the end node [m]."""
    curvature_1pm: float = 0.0
    """Signed curvature of the centre line [1/m], positive = turning left from FROM to TO."""
    traffic: Traffic = "bi"
    """``"bi"`` (two-way) or ``"uni"`` (one-way, FROM -> TO)."""
    lanes: int = 2
    """Total number of lanes."""
    lane_width_m: float = 3.5
    """Lane width [m]."""
    speed_limit_mps: float = 13.9
    """Speed limit [m/s]."""
    hazards: tuple[NetworkHazard, ...] = field(default_factory=tuple)
    """Parked vehicles along the street."""

    def __post_init__(self) -> None:
        if self.traffic not in ("uni", "bi"):
            raise InvalidInputError(f"street {self.name}: traffic must be 'uni' or 'bi', got "
                                    f"{self.traffic!r}")
        if not isinstance(self.lanes, int) or not 1 <= self.lanes <= 8:
            raise InvalidInputError(f"street {self.name}: lanes must be an integer in [1, 8], got "
                                    f"{self.lanes!r}")
        if self.traffic == "bi" and self.lanes % 2:
            raise InvalidInputError(f"street {self.name}: a two-way street needs an even number of "
                                    f"lanes, got {self.lanes}")
        if not 2.0 <= self.lane_width_m <= 6.0:
            raise InvalidInputError(f"street {self.name}: lane_width_m must lie in [2, 6] m, got "
                                    f"{self.lane_width_m}")
        if not 1.0 <= self.speed_limit_mps <= 40.0:
            raise InvalidInputError(f"street {self.name}: speed_limit_mps must lie in [1, 40] m/s, got "
                                    f"{self.speed_limit_mps}")
        chord = self.chord_m
        if chord < 5.0:
            raise InvalidInputError(f"street {self.name}: its nodes are {chord:.2f} m apart; at least "
                                    "5 m is needed")
        if abs(self.curvature_1pm) * chord / 2.0 >= 1.0:
            raise InvalidInputError(
                f"street {self.name}: curvature_1pm {self.curvature_1pm} is too tight for nodes "
                f"{chord:.1f} m apart (need |curvature| < {2.0 / chord:.4f} 1/m)")
        length = self.length_m
        for hazard in self.hazards:
            if hazard.s_m > length:
                raise InvalidInputError(f"street {self.name}: hazard at s_m {hazard.s_m} lies beyond "
                                        f"the street's length {length:.1f} m")

    @property
    def chord_m(self) -> float:
        """Straight-line distance between the nodes [m]."""
        return math.dist(self.start_xy_m, self.end_xy_m)

    @property
    def arc_angle_rad(self) -> float:
        """Heading change along the centre line [rad] (0 for a straight street)."""
        return 2.0 * math.asin(self.curvature_1pm * self.chord_m / 2.0)

    @property
    def length_m(self) -> float:
        """Length of the centre line [m]."""
        if self.curvature_1pm == 0.0:
            return self.chord_m
        return self.arc_angle_rad / self.curvature_1pm

    @property
    def start_heading_rad(self) -> float:
        """Heading of the centre line at the start node [rad]."""
        (x0, y0), (x1, y1) = self.start_xy_m, self.end_xy_m
        return math.atan2(y1 - y0, x1 - x0) - self.arc_angle_rad / 2.0

    def centre_line(self, n_points: int = 50) -> np.ndarray:
        """World points of the centre line from FROM to TO, shape (n_points, 2) [m].

        Parameters
        ----------
        n_points
            Number of points, evenly spaced along the street.
        """
        s = np.linspace(0.0, self.length_m, n_points)
        return _arc_points(self.start_xy_m, self.start_heading_rad, self.curvature_1pm, s)


def _arc_points(start_xy: tuple[float, float], heading: float, kappa: float, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` of a constant-curvature curve from a start pose."""
    x0, y0 = start_xy
    if abs(kappa) < 1e-12:
        return np.column_stack([x0 + s * math.cos(heading), y0 + s * math.sin(heading)])
    phi = heading + kappa * s
    return np.column_stack([x0 + (np.sin(phi) - math.sin(heading)) / kappa,
                            y0 - (np.cos(phi) - math.cos(heading)) / kappa])


@dataclass(frozen=True)
class RouteSegment:
    """What one leg of a route hands the mid-level: road type, limits, reference path, hazards.

    Everything is expressed in the segment's own road frame: ``s`` along the travel direction
    from the segment's first node, ``d`` positive left, ``d = 0`` on the centre line of the
    ego's (right-hand) lane.
    """

    street: Street
    """The street driven."""
    forward: bool
    """True when driven FROM -> TO, False for the reverse direction of a two-way street."""
    start_xy_m: tuple[float, float]
    """World position of the ego lane's centre line at the start of the segment [m]."""
    start_heading_rad: float
    """Heading of the ego lane's centre line at the start [rad]."""
    curvature_1pm: float
    """Constant curvature of the ego lane's centre line [1/m]."""
    length_m: float
    """Length of the ego lane's centre line [m]."""
    hazards: tuple[tuple[float, float, float, float, str, Closeness], ...]
    """Hazards as ``(s_m, d_m, length_m, width_m, kind, closeness)`` of their centres, sorted by s."""

    @property
    def traffic(self) -> Traffic:
        """Road type: ``"uni"`` or ``"bi"``."""
        return self.street.traffic

    @property
    def speed_limit_mps(self) -> float:
        """Speed limit [m/s]."""
        return self.street.speed_limit_mps

    @property
    def lane_width_m(self) -> float:
        """Lane width [m]."""
        return self.street.lane_width_m

    @property
    def lanes(self) -> int:
        """Total lanes of the street."""
        return self.street.lanes

    @property
    def right_edge_d_m(self) -> float:
        """Right road edge in the segment's road frame [m]."""
        return -self.lane_width_m / 2.0

    @property
    def left_edge_d_m(self) -> float:
        """Left road edge in the segment's road frame [m]."""
        return self.right_edge_d_m + self.lanes * self.lane_width_m

    def centre_line(self, n_points: int = 50) -> np.ndarray:
        """World points of the ego lane's centre line, shape (n_points, 2) [m].

        Parameters
        ----------
        n_points
            Number of points, evenly spaced along the lane.
        """
        s = np.linspace(0.0, self.length_m, n_points)
        return _arc_points(self.start_xy_m, self.start_heading_rad, self.curvature_1pm, s)

    def reference_path(self) -> ReferencePath:
        """The ego lane's centre line as a :class:`scenarios.ReferencePath`."""
        return ReferencePath([(self.length_m, self.curvature_1pm)], self.start_xy_m,
                             self.start_heading_rad)

    def road(self) -> Road:
        """The segment as a :class:`scenarios.Road` (ego lane plus the lanes to its left)."""
        return Road(self.reference_path(), lane_width_m=self.lane_width_m, n_lanes=self.lanes,
                    traffic=self.traffic, speed_limit_mps=self.speed_limit_mps, name=self.street.name)

    def hazard_objects(self) -> list[Hazard]:
        """The hazards as :class:`scenarios.Hazard` objects in this segment's road frame."""
        return [Hazard(s_m=s, d_m=d, length_m=length, width_m=width, kind=kind, closeness=closeness,
                       side="right" if d < 0 else "left")
                for s, d, length, width, kind, closeness in self.hazards]


class RoadNetwork:
    """Streets between named intersections; see the module docstring.

    Parameters
    ----------
    nodes
        ``name -> (x_m, y_m)`` world positions of the intersections.
    streets
        The streets; their nodes must be in ``nodes``.
    """

    def __init__(self, nodes: Mapping[str, tuple[float, float]], streets: list[Street]) -> None:
        self.nodes = {str(k): (float(v[0]), float(v[1])) for k, v in nodes.items()}
        self.streets = tuple(streets)
        self.graph = nx.MultiDiGraph()
        for name, xy in self.nodes.items():
            self.graph.add_node(name, xy=xy)
        for index, street in enumerate(self.streets):
            for node in (street.start, street.end):
                if node not in self.nodes:
                    raise InvalidInputError(f"street {street.name} refers to unknown node {node!r}")
            self.graph.add_edge(street.start, street.end, key=(index, True), street=index, forward=True,
                                length_m=street.length_m)
            if street.traffic == "bi":
                self.graph.add_edge(street.end, street.start, key=(index, False), street=index,
                                    forward=False, length_m=street.length_m)

    def segment(self, street_index: int, forward: bool = True) -> RouteSegment:
        """The route segment of driving one street in one direction.

        Parameters
        ----------
        street_index
            Index of the street in :attr:`streets`.
        forward
            True to drive it from its FROM node to its TO node, False the other way.
        """
        street = self.streets[street_index]
        if not forward and street.traffic != "bi":
            raise InvalidInputError(f"street {street.name} is one-way ({street.start} -> {street.end})")
        offset = -(street.lanes - 1) * street.lane_width_m / 2.0  # ego lane = rightmost lane
        kappa_c = street.curvature_1pm if forward else -street.curvature_1pm
        length_c = street.length_m
        if forward:
            start_c, heading_c = street.start_xy_m, street.start_heading_rad
        else:
            start_c = street.end_xy_m
            heading_c = street.start_heading_rad + street.arc_angle_rad + math.pi
        # Offsetting a constant-curvature curve by d (left positive) scales its radius by (1 - kappa d).
        scale = 1.0 - kappa_c * offset
        start = (start_c[0] - offset * math.sin(heading_c), start_c[1] + offset * math.cos(heading_c))
        hazards = []
        for h in street.hazards:
            s_c = h.s_m if forward else length_c - h.s_m
            side = h.side if forward else ("left" if h.side == "right" else "right")
            hazards.append((s_c * scale, _hazard_offset(h, side, street, offset), h.length_m, h.width_m,
                            h.kind, h.closeness))
        hazards.sort(key=lambda item: item[0])
        return RouteSegment(street=street, forward=forward, start_xy_m=start, start_heading_rad=heading_c,
                            curvature_1pm=kappa_c / scale, length_m=length_c * scale,
                            hazards=tuple(hazards))


def _hazard_offset(hazard: NetworkHazard, side: str, street: Street, lane_offset: float) -> float:
    """Lateral offset of a hazard's centre in the ego-lane road frame [m]."""
    half_road = street.lanes * street.lane_width_m / 2.0
    if hazard.closeness == "near":
        outward = (0.5 - NEAR_FRACTION_ON_LANE) * hazard.width_m  # centre beyond the road edge [m]
    else:
        outward = FAR_GAP_M + 0.5 * hazard.width_m
    centre_from_street_axis = -(half_road + outward) if side == "right" else half_road + outward
    return centre_from_street_axis - lane_offset


# File loading ---------------------------------------------------------------------------------
def _require(mapping: Mapping[str, Any], key: str, where: str, path: Path) -> Any:
    if key not in mapping:
        raise ScenarioFileError(f"{path}: {where} is missing the field '{key}'")
    return mapping[key]


def _number(value: Any, where: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioFileError(f"{path}: {where} must be a finite number, got {value!r}")
    return float(value)


def network_from_dict(data: object, path: Path) -> RoadNetwork:
    """Build a network from parsed file content; ``path`` names the file in error messages."""
    if not isinstance(data, Mapping):
        raise ScenarioFileError(f"{path}: the top level must be a table/object")
    if data.get("format") != NETWORK_FORMAT:
        raise ScenarioFileError(f"{path}: field 'format' must be {NETWORK_FORMAT!r}, got "
                                f"{data.get('format')!r}")
    if data.get("version") != NETWORK_VERSION:
        raise ScenarioFileError(f"{path}: field 'version' must be {NETWORK_VERSION}, got "
                                f"{data.get('version')!r}")
    raw_nodes = _require(data, "nodes", "the file", path)
    if not isinstance(raw_nodes, Mapping) or not raw_nodes:
        raise ScenarioFileError(f"{path}: field 'nodes' must be a non-empty table of name = [x_m, y_m]")
    nodes: dict[str, tuple[float, float]] = {}
    for name, xy in raw_nodes.items():
        if not isinstance(xy, list | tuple) or len(xy) != 2:
            raise ScenarioFileError(f"{path}: field 'nodes.{name}' must be [x_m, y_m], got {xy!r}")
        nodes[name] = (_number(xy[0], f"field 'nodes.{name}[0]'", path),
                       _number(xy[1], f"field 'nodes.{name}[1]'", path))
    raw_streets = _require(data, "streets", "the file", path)
    if not isinstance(raw_streets, list) or not raw_streets:
        raise ScenarioFileError(f"{path}: field 'streets' must be a non-empty list")
    streets = []
    for i, raw in enumerate(raw_streets):
        where = f"streets[{i}]"
        if not isinstance(raw, Mapping):
            raise ScenarioFileError(f"{path}: {where} must be a table/object")
        start, end = _require(raw, "from", where, path), _require(raw, "to", where, path)
        for field_name, node in (("from", start), ("to", end)):
            if not isinstance(node, str) or node not in nodes:
                raise ScenarioFileError(f"{path}: field '{where}.{field_name}' names unknown node "
                                        f"{node!r}; nodes are {sorted(nodes)}")
        hazards = []
        raw_hazards = raw.get("hazards", [])
        if not isinstance(raw_hazards, list):
            raise ScenarioFileError(f"{path}: field '{where}.hazards' must be a list, got "
                                    f"{type(raw_hazards).__name__} {raw_hazards!r}")
        for j, h in enumerate(raw_hazards):
            hwhere = f"{where}.hazards[{j}]"
            if not isinstance(h, Mapping):
                raise ScenarioFileError(f"{path}: {hwhere} must be a table/object")
            try:
                hazards.append(NetworkHazard(
                    s_m=_number(_require(h, "s_m", hwhere, path), f"field '{hwhere}.s_m'", path),
                    kind=str(h.get("kind", "van")),
                    # Checked against the allowed values by NetworkHazard itself.
                    closeness=cast(Closeness, str(h.get("closeness", "far"))),
                    side=str(h.get("side", "right"))))
            except InvalidInputError as error:
                raise ScenarioFileError(f"{path}: {hwhere}: {error}") from None
        lanes = raw.get("lanes", 2)
        if not isinstance(lanes, int) or isinstance(lanes, bool):
            raise ScenarioFileError(f"{path}: field '{where}.lanes' must be an integer, got {lanes!r}")
        try:
            streets.append(Street(
                name=str(raw.get("name", f"{start}-{end}")), start=start, end=end,
                start_xy_m=nodes[start], end_xy_m=nodes[end],
                curvature_1pm=_number(raw.get("curvature_1pm", 0.0), f"field '{where}.curvature_1pm'",
                                      path),
                traffic=cast(Traffic, str(raw.get("traffic", "bi"))), lanes=lanes,  # checked by Street
                lane_width_m=_number(raw.get("lane_width_m", 3.5), f"field '{where}.lane_width_m'", path),
                speed_limit_mps=_number(raw.get("speed_limit_mps", 13.9),
                                        f"field '{where}.speed_limit_mps'", path),
                hazards=tuple(hazards)))
        except InvalidInputError as error:
            raise ScenarioFileError(f"{path}: {where}: {error}") from None
    return RoadNetwork(nodes, streets)


def load_network(path: str | Path) -> RoadNetwork:
    """Load a road network from a JSON or TOML file (format in the module docstring).

    Parameters
    ----------
    path
        A ``.json`` or ``.toml`` network file.

    Raises
    ------
    ScenarioFileError
        The file is missing, unparsable, or a field is wrong; the message names the file and field.
    """
    path = Path(path)
    data = read_document(path, "network file")
    return network_from_dict(data, path)


def default_network() -> RoadNetwork:
    """The shipped urban neighbourhood.

    A 3 x 3 grid of intersections, straight and curved streets, one- and two-way, with vans and trucks
    parked along them (some close together).
    """
    resource = resources.files("scenarios").joinpath("default_network.json")
    with resources.as_file(resource) as file_path:
        return load_network(file_path)
