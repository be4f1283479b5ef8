"""Lanelet2 maps (``.osm``, extra ``lanelet2``), read by :mod:`scenarios.lanelet2_io` with their route.

A map holds roads, not traffic: the route (origin, start, goal) comes from the sidecar
``<map>.route.toml`` beside it (:func:`scenarios.lanelet2_io.route_file_for`). With it the map
reads as a road (:func:`scenarios.load_road`) or as a scenario with the ego and no other road
users (:func:`scenarios.load_scenario`, ``--scenario map.osm``). The conversion module is imported
on the first file, so registering the format costs nothing.
"""

from __future__ import annotations

from pathlib import Path

from scenarios.io import ScenarioFormat, register_format
from scenarios.road import Road
from scenarios.spec import ScenarioSpec

__all__ = ["read_lanelet2_road", "read_lanelet2_scenario"]


def read_lanelet2_road(path: Path) -> Road:
    """A Lanelet2 map's road along its sidecar's route (:func:`scenarios.lanelet2_io.load_lanelet2_road`).

    Parameters
    ----------
    path
        The ``.osm`` map.

    Returns
    -------
    Road
        The route's road.
    """
    from scenarios.lanelet2_io import load_lanelet2_road

    return load_lanelet2_road(path)


def read_lanelet2_scenario(path: Path) -> ScenarioSpec:
    """A scenario on a Lanelet2 map (:func:`scenarios.lanelet2_io.load_lanelet2_scenario`).

    Parameters
    ----------
    path
        The ``.osm`` map.

    Returns
    -------
    ScenarioSpec
        The ego on the route's road, no other road users.
    """
    from scenarios.lanelet2_io import load_lanelet2_scenario

    return load_lanelet2_scenario(path)


register_format(ScenarioFormat("lanelet2", (".osm",), "a Lanelet2 map (OSM XML) with a route sidecar",
                               read=read_lanelet2_scenario, read_road=read_lanelet2_road))
