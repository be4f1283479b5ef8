"""The route tier: the shortest milestone plan through a :class:`scenarios.RoadNetwork`.

:func:`plan_route` runs Dijkstra on street length over the network's directed graph (a one-way
street is an edge in its legal direction only) and returns a :class:`Route` of
:class:`scenarios.RouteSegment` objects; each segment hands the mid-level its road type and
limits, the reference path of the ego's lane and the hazards along it
(:meth:`~scenarios.RouteSegment.road`, :meth:`~scenarios.RouteSegment.hazard_objects`), and
:meth:`planner.Planner.set_road` moves the planner to it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import networkx as nx

from preempt_base import InvalidInputError
from scenarios import RoadNetwork, RouteSegment

__all__ = ["Route", "plan_route"]


@dataclass(frozen=True)
class Route:
    """A milestone plan: the nodes passed and the segment driven between each pair."""

    milestones: tuple[str, ...]
    """Nodes from start to goal."""
    segments: tuple[RouteSegment, ...]
    """One segment per consecutive pair of milestones."""

    @property
    def length_m(self) -> float:
        """Total length along the ego lanes [m]."""
        return float(sum(seg.length_m for seg in self.segments))


def plan_route(network: RoadNetwork, start: str, goal: str) -> Route:
    """The shortest milestone plan from ``start`` to ``goal`` (Dijkstra on street length).

    Parameters
    ----------
    network
        The road network.
    start
        Name of the start node.
    goal
        Name of the goal node.

    Raises
    ------
    InvalidInputError
        An unknown node, or no legal route (one-way streets) from start to goal.
    """
    for name, node in (("start", start), ("goal", goal)):
        if node not in network.nodes:
            raise InvalidInputError(f"{name} node {node!r} is not in the network; nodes are "
                                    f"{sorted(network.nodes)}")
    try:
        path = nx.dijkstra_path(network.graph, start, goal, weight=_min_edge_length)
    except nx.NetworkXNoPath:
        raise InvalidInputError(f"no legal route from {start!r} to {goal!r} (mind one-way streets)"
                                ) from None
    segments = []
    for a, b in itertools.pairwise(path):
        edges = network.graph.get_edge_data(a, b)
        best = min(edges.values(), key=lambda e: e["length_m"])
        segments.append(network.segment(best["street"], best["forward"]))
    return Route(milestones=tuple(path), segments=tuple(segments))


def _min_edge_length(_u: str, _v: str, edges: dict[Any, dict[str, Any]]) -> float:
    return min(e["length_m"] for e in edges.values())
