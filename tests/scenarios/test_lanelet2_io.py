"""Lanelet2 maps in: maps built and written with lanelet2 itself, read back as the project's road."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

pytest.importorskip("lanelet2", reason='Lanelet2 tests need the "lanelet2" extra: '
                                       'pip install "preemptive-planner[lanelet2]"')

from lanelet2.core import LaneletMap

from preempt_base import ScenarioFileError
from preempt_cli import main
from scenarios import ParkingArea, load_road, load_scenario
from scenarios.lanelet2_io import Lanelet2Route, load_lanelet2_road, route_file_for
from tests.scenarios import lanelet2_maps as l2


@pytest.fixture
def street(tmp_path):
    path, ids = l2.tapered_street(tmp_path / "street.osm")
    l2.route_file(path, start_lanelet=ids["first"], goal_lanelet=ids["last"])
    return path, ids


def test_route_through_the_map_is_the_road(street):
    path, _ids = street
    road = load_road(path)
    # Two lanes, the left one the opposite lanelet sharing the first's left bound.
    assert (road.n_lanes, road.traffic) == (2, "bi")
    assert road.reference_path.length_m == pytest.approx(160.0, abs=0.01)
    # The lowest speed limit of the route: 30 km/h on the last lanelet.
    assert road.speed_limit_mps == pytest.approx(30.0 / 3.6)
    assert road.lane_width_m == pytest.approx(3.0, abs=0.01)
    # Independent reference: shapely's distances from the centre to the bounds the map was built with.
    left = shapely.LineString([(0.0, 1.75), (60.0, 1.75), (100.0, 1.5), (160.0, 1.5)])
    right = shapely.LineString([(0.0, -1.75), (60.0, -1.75), (100.0, -1.5), (160.0, -1.5)])
    s = np.linspace(0.5, 159.5, 80)
    x, y = road.reference_path.to_cartesian(s, np.zeros_like(s))
    centre = shapely.points(x, y)
    to_left, to_right = shapely.distance(centre, left), shapely.distance(centre, right)
    np.testing.assert_allclose(road.lane_width_at(s), to_left + to_right, atol=0.01)
    # The edges lie w/2 either side of the path, so each is off its bound by as much as Lanelet2's
    # centre line is off the middle (its centre line of the taper lies up to 12.5 cm aside).
    ex, ey = road.reference_path.to_cartesian(s, road.right_edge_at(s))
    off = shapely.distance(shapely.points(ex, ey), right)
    np.testing.assert_allclose(off, np.abs(to_left - to_right) / 2, atol=0.01)


def test_parking_beside_the_route_is_kerbside_context(street):
    path, ids = street
    (area,) = load_road(path).parking_areas  # the one 40 m off the road is not kerbside
    assert isinstance(area, ParkingArea) and area.source_id == ids["near_parking"]
    assert (area.s_start_m, area.s_end_m) == pytest.approx((20.0, 45.0), abs=0.01)
    assert (area.d_min_m, area.d_max_m) == pytest.approx((-4.4, -1.9), abs=0.02)
    assert area.side == "right"


def test_start_and_goal_as_positions(tmp_path):
    path, _ids = l2.tapered_street(tmp_path / "street.osm")
    l2.route_file(path, start_xy_m=(10.0, 0.2), goal_xy_m=(150.0, 0.0), start_speed_mps=6.0)
    spec = load_scenario(path)
    assert spec.ego_start_s_m == pytest.approx(10.0, abs=0.01)
    assert spec.ego_start_d_m == pytest.approx(0.2, abs=0.01)
    assert spec.end_s_m == pytest.approx(150.0, abs=0.01) and spec.ego_start_speed_mps == 6.0
    assert spec.hazards == () and spec.road.traffic == "bi"


def test_route_given_in_python_equals_the_sidecar(street):
    path, ids = street
    route = Lanelet2Route(l2.ORIGIN, start_lanelet=ids["first"], goal_lanelet=ids["last"])
    assert load_lanelet2_road(path, route) == load_road(path)


def test_curved_map_is_followed_within_the_smoothing_tolerance(tmp_path):
    radius, angle = 40.0, 1.2
    a = np.linspace(0.0, angle, 25)
    lanelet_map = LaneletMap()
    lanes = []
    for lo, hi in ((0, 13), (12, 25)):  # two lanelets meeting at a shared vertex
        arc = a[lo:hi]
        inner, outer = radius - 1.75, radius + 1.75
        left = l2.points(np.column_stack([inner * np.sin(arc), radius - inner * np.cos(arc)]))
        right = l2.points(np.column_stack([outer * np.sin(arc), radius - outer * np.cos(arc)]))
        if lanes:  # share the end points of the previous lanelet
            left[0], right[0] = lanes[-1].leftBound[-1], lanes[-1].rightBound[-1]
        lanes.append(l2.lanelet(l2.line(left), l2.line(right)))
        lanelet_map.add(lanes[-1])
    path = l2.save(lanelet_map, tmp_path / "curve.osm")
    l2.route_file(path, start_lanelet=lanes[0].id, goal_lanelet=lanes[1].id)
    road = load_road(path)
    centre = np.column_stack([radius * np.sin(a), radius * (1.0 - np.cos(a))])
    _s, d = road.reference_path.to_frenet(centre[:, 0], centre[:, 1])
    assert float(np.abs(d).max()) < 0.25
    assert road.reference_path.length_m == pytest.approx(radius * angle, rel=0.01)
    assert road.lane_width_profile is None and road.lane_width_m == pytest.approx(3.5, abs=0.02)


# --- bad input: ScenarioFileError naming the file and the element ------------------------------

def test_no_route_between_the_lanelets(street):
    path, ids = street
    l2.route_file(path, start_lanelet=ids["last"], goal_lanelet=ids["first"])  # against the lanelets
    with pytest.raises(ScenarioFileError, match=rf"street.osm: route from lanelet \[{ids['last']}\] to "
                                                rf"lanelet \[{ids['first']}\]: no route along successors"):
        load_road(path)


def test_unknown_lanelet_id(street):
    path, ids = street
    l2.route_file(path, start_lanelet=ids["first"], goal_lanelet=987654)
    with pytest.raises(ScenarioFileError,
                       match=r"street.osm: goal_lanelet 987654: no such lanelet in the map \(its 4 lanelets"):
        load_road(path)


def test_position_on_no_lanelet(street):
    path, ids = street
    l2.route_file(path, start_xy_m=(30.0, -30.0), goal_lanelet=ids["last"])
    with pytest.raises(ScenarioFileError, match=r"street.osm: start_xy_m \(30, -30\) m lies on no lanelet"):
        load_road(path)


@pytest.mark.parametrize("content,match", [
    ("hello, not xml", "not well-formed XML"),
    ('<?xml version="1.0"?>\n<osm version="0.6"><relation id="5"><tag k="type" v="lanelet"/></relation>'
     '</osm>\n', "not a Lanelet2 map Lanelet2 can read: .*5"),
    ('<?xml version="1.0"?>\n<osm version="0.6"><node id="1" lat="49" lon="8.4"/></osm>\n',
     "not a Lanelet2 map: it holds no lanelets"),
    ('<?xml version="1.0"?>\n<!DOCTYPE osm [<!ENTITY a "aaaa">]>\n<osm>&a;</osm>\n',
     "a DOCTYPE or ENTITY declaration; none is allowed"),
])
def test_a_file_that_is_not_a_lanelet2_map(tmp_path, content, match):
    path = tmp_path / "town.osm"
    path.write_text(content)
    l2.route_file(path, start_lanelet=1, goal_lanelet=2)
    with pytest.raises(ScenarioFileError, match=rf"town.osm.*{match}"):
        load_road(path)


@pytest.mark.parametrize("keys,match", [
    ({}, "needs its start as either start_lanelet"),
    ({"start_lanelet": 1, "start_xy_m": (0.0, 0.0), "goal_lanelet": 2}, "not both"),
    ({"start_lanelet": 1, "goal_lanelet": 2, "speed": 3.0}, "key 'speed': unknown"),
    ({"start_lanelet": "one", "goal_lanelet": 2}, "key 'start_lanelet': expected int"),
])
def test_bad_route_file_names_it_and_the_key(street, keys, match):
    path, _ids = street
    sidecar = l2.route_file(path, **keys)
    with pytest.raises(ScenarioFileError, match=rf"street.route.toml: .*{match}"):
        load_road(path)
    assert sidecar == route_file_for(path)


def test_a_map_without_its_route_file(street):
    path, _ids = street
    route_file_for(path).unlink()
    with pytest.raises(ScenarioFileError, match=r"street.route.toml: no route file; a Lanelet2 map needs"):
        load_scenario(path)


# --- driven from the command line ----------------------------------------------------------------

def test_drive_a_lanelet2_map(street, tmp_path):
    path, _ids = street
    out = tmp_path / "run"
    assert main(["drive", "--scenario", str(path), "--policy", "human", "--out", str(out), "--no-plots"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"] == "goal"


def test_drive_refuses_a_map_without_a_route_and_writes_nothing(street, tmp_path, capsys):
    path, _ids = street
    route_file_for(path).unlink()
    out = tmp_path / "run"
    assert main(["drive", "--scenario", str(path), "--policy", "human", "--out", str(out), "--no-plots"]) == 2
    assert "street.route.toml: no route file" in capsys.readouterr().err
    assert not out.exists()


def test_the_osm_suffix_is_the_lanelet2_format():
    from scenarios.io import format_for

    fmt = format_for("maps/Town.OSM")
    assert fmt.name == "lanelet2" and fmt.read is not None and fmt.read_road is not None
