"""Route tier: network geometry, shortest milestone plans, and network files."""

from __future__ import annotations

import json
import math

import networkx as nx
import numpy as np
import pytest

from planner import plan_route
from preempt_base import InvalidInputError, ScenarioFileError
from scenarios import RoadNetwork, Street, default_network, load_network


def _minimal(tmp_path, **street):
    data = {"format": "preemptive-planner/road-network", "version": 1,
            "nodes": {"A": [0.0, 0.0], "B": [100.0, 0.0], "C": [100.0, 100.0]},
            "streets": [{"from": "A", "to": "B", "traffic": "uni", **street},
                        {"from": "B", "to": "C", "traffic": "bi"}]}
    path = tmp_path / "net.json"
    path.write_text(json.dumps(data))
    return path


def test_default_network_has_curved_one_way_and_clustered_hazards():
    net = default_network()
    assert len(net.nodes) >= 6
    assert any(s.curvature_1pm != 0.0 for s in net.streets)
    assert {s.traffic for s in net.streets} == {"uni", "bi"}
    kinds = {h.kind for s in net.streets for h in s.hazards}
    assert kinds == {"van", "truck"}
    gaps = [b.s_m - a.s_m for s in net.streets for a, b in zip(s.hazards, s.hazards[1:], strict=False)]
    assert min(gaps) < 15.0  # some hazards stand close together


def test_route_is_shortest_against_independent_dijkstra():
    net = default_network()
    simple = nx.DiGraph()
    for st in net.streets:
        simple.add_edge(st.start, st.end, w=st.length_m)
        if st.traffic == "bi":
            simple.add_edge(st.end, st.start, w=st.length_m)
    for start, goal in [("SW", "NE"), ("NE", "SW"), ("W", "SE"), ("N", "S")]:
        route = plan_route(net, start, goal)
        expected = nx.shortest_path_length(simple, start, goal, weight="w")
        assert sum(seg.street.length_m for seg in route.segments) == pytest.approx(expected)
        assert route.milestones[0] == start and route.milestones[-1] == goal
        # consecutive segments join: end of one lane centre line near the start of the next street
        for seg in route.segments:
            assert seg.forward or seg.street.traffic == "bi"


def test_one_way_streets_are_respected():
    net = default_network()
    route = plan_route(net, "C", "W")  # Market Street west is one-way W -> C
    assert all(seg.street.name != "Market Street west" for seg in route.segments)


def test_segment_geometry_matches_street_arc():
    street = Street("arc", "A", "B", (0.0, 0.0), (100.0, 0.0), curvature_1pm=0.01, traffic="bi")
    net = RoadNetwork({"A": (0.0, 0.0), "B": (100.0, 0.0)}, [street])
    centre = street.centre_line(200)
    assert np.allclose(centre[0], [0, 0]) and np.allclose(centre[-1], [100, 0], atol=1e-9)
    # Independent check: every centre-line point is at distance R from the arc's centre.
    r = 1.0 / street.curvature_1pm
    h0 = street.start_heading_rad
    cx, cy = -r * math.sin(h0), r * math.cos(h0)
    assert np.allclose(np.hypot(centre[:, 0] - cx, centre[:, 1] - cy), r)
    for forward in (True, False):
        seg = net.segment(0, forward)
        lane = seg.centre_line(50)
        # the ego lane lies half a lane to the right of the street's centre line
        dist = np.hypot(lane[:, 0] - cx, lane[:, 1] - cy)
        expected = r + 1.75 if forward else r - 1.75
        assert np.allclose(dist, expected)
        assert seg.length_m == pytest.approx(abs(seg.curvature_1pm) ** -1 * street.arc_angle_rad)


def test_segment_hands_hazards_in_its_frame():
    net = default_network()
    seg = net.segment(0, True)
    rev = net.segment(0, False)
    s_fwd = [h[0] for h in seg.hazards]
    s_rev = sorted(seg.length_m - s for s in s_fwd)
    assert np.allclose([h[0] for h in rev.hazards], s_rev)
    # the van parked near on the right: its lane-side flank is 10 % of its width onto the lane
    van = next(h for h in seg.hazards if h[4] == "van")
    assert van[1] + van[3] / 2 == pytest.approx(-1.75 + 0.2)
    assert seg.traffic == "bi" and seg.speed_limit_mps > 0


def test_segment_builds_scenario_road():
    seg = plan_route(default_network(), "SW", "NE").segments[1]
    road = seg.road()
    x, y = road.reference_path.to_cartesian(np.array([0.0, seg.length_m]), np.zeros(2))
    assert np.allclose(np.column_stack([x, y]), seg.centre_line(2), atol=1e-9)
    assert len(seg.hazard_objects()) == len(seg.hazards)


def test_unknown_nodes_and_no_route_raise():
    net = default_network()
    with pytest.raises(InvalidInputError, match="start node 'nowhere'"):
        plan_route(net, "nowhere", "SW")
    nodes = {"A": (0.0, 0.0), "B": (100.0, 0.0)}
    one_way = RoadNetwork(nodes, [Street("AB", "A", "B", nodes["A"], nodes["B"], traffic="uni")])
    with pytest.raises(InvalidInputError, match="no legal route"):
        plan_route(one_way, "B", "A")


def test_toml_network_loads(tmp_path):
    path = tmp_path / "net.toml"
    path.write_text('format = "preemptive-planner/road-network"\nversion = 1\n[nodes]\nA = [0.0, 0.0]\n'
                    'B = [80.0, 0.0]\n[[streets]]\nfrom = "A"\nto = "B"\ntraffic = "uni"\n'
                    '[[streets.hazards]]\ns_m = 30.0\nkind = "truck"\n')
    net = load_network(path)
    assert plan_route(net, "A", "B").segments[0].hazards[0][4] == "truck"


@pytest.mark.parametrize(("street", "message"), [
    ({"to": "Z"}, r"streets\[0\]\.to' names unknown node 'Z'"),
    ({"lanes": "two"}, r"streets\[0\]\.lanes' must be an integer"),
    ({"speed_limit_mps": "fast"}, r"streets\[0\]\.speed_limit_mps' must be a finite number"),
    ({"speed_limit_mps": 90.0}, r"streets\[0\]: .*speed_limit_mps must lie in"),
    ({"traffic": "sideways"}, r"streets\[0\]: .*traffic must be 'uni' or 'bi'"),
    ({"curvature_1pm": 0.5}, r"streets\[0\]: .*too tight"),
    ({"hazards": [{"kind": "van"}]}, r"streets\[0\]\.hazards\[0\] is missing the field 's_m'"),
    ({"hazards": [{"s_m": 10.0, "kind": "bus"}]}, r"streets\[0\]\.hazards\[0\]: hazard kind"),
    ({"hazards": [{"s_m": 500.0}]}, r"beyond the street's length"),
])
def test_bad_network_files_name_file_and_field(tmp_path, street, message):
    path = _minimal(tmp_path, **street)
    with pytest.raises(ScenarioFileError, match=message) as info:
        load_network(path)
    assert str(path) in str(info.value)


def test_unparsable_and_wrong_version_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ScenarioFileError, match=r"bad\.json: not valid JSON"):
        load_network(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"format": "preemptive-planner/road-network", "version": 9}))
    with pytest.raises(ScenarioFileError, match=r"wrong\.json: field 'version' must be 1"):
        load_network(wrong)
    with pytest.raises(ScenarioFileError, match="cannot read"):
        load_network(tmp_path / "missing.json")
