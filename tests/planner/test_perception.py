"""Perception at the planner's boundary: every kind of the table, classified into the context."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import RoadUserTrack
from planner import Planner, default_generators
from scenarios import ROAD_USER_KINDS, Hazard, ObservedObject, study_scenario
from vehicle import VehicleParams

SPEC = study_scenario("van-near-bi")
STATE = np.array([20.0, 0.0, 0.0, 10.0, 0.0])


@dataclass(frozen=True)
class Seen:
    """A perceived object with the contract's fields."""

    kind: str
    s_m: float
    d_m: float
    length_m: float = 4.5
    width_m: float = 1.8
    vs_mps: float = 0.0
    vd_mps: float = 0.0
    parked: bool = False
    predicted: np.ndarray | None = None


@pytest.fixture(scope="module")
def planner():
    return Planner(SPEC.road, default_generators(VehicleParams(), "lane-keeping"))


def _buckets(context):
    ex = context.extras
    return {name: len(ex[name]) for name in ("all_hazards", "pedestrians", "oncoming", "road_users")} | {
        "hazards": len(context.hazards)}


@pytest.mark.parametrize(("obj", "expected"), [
    # A moving car ahead: a road user only.
    (Seen("car", 60.0, 0.0, vs_mps=8.0), {"road_users": 1}),
    # Stopped in traffic: still a road user (followed or passed), not a hazard.
    (Seen("car", 60.0, 0.0), {"road_users": 1}),
    # Parked beside the lane: a hazard for the learned generator as well.
    (Seen("car", 60.0, -2.6, parked=True), {"all_hazards": 1, "hazards": 1}),
    (Seen("parkedVehicle", 60.0, -2.6), {"all_hazards": 1, "hazards": 1}),
    # A car against the road's direction is oncoming traffic.
    (Seen("car", 60.0, 3.5, vs_mps=-9.0), {"oncoming": 1, "road_users": 1}),
    (Seen("bicycle", 60.0, -1.0, length_m=1.8, width_m=0.6, vs_mps=4.0), {"road_users": 1}),
    (Seen("bus", 60.0, 0.0, length_m=12.0, width_m=2.55, vs_mps=5.0), {"road_users": 1}),
    (Seen("pedestrian", 60.0, -2.6, length_m=0.6, width_m=0.6, vd_mps=1.4),
     {"pedestrians": 1, "road_users": 1}),
    # Standing obstacles that hide nobody keep their footprint, outside the learned generator.
    (Seen("pillar", 60.0, -1.5, 0.5, 0.5), {"all_hazards": 1}),
    (Seen("a-kind-nobody-listed", 60.0, -1.0, 1.0, 1.0), {"all_hazards": 1}),
    # An unknown thing that moves is a road user.
    (Seen("unknown", 60.0, 0.0, 1.0, 1.0, vs_mps=3.0), {"road_users": 1}),
    # Far beside the road: nothing the body can reach.
    (Seen("building", 60.0, 40.0, 10.0, 10.0), {}),
    # Longer than a hazard can be: cut into pieces along the road.
    (Seen("roadBoundary", 60.0, -2.2, 70.0, 0.5), {"all_hazards": 3}),
])
def test_each_kind_goes_to_its_bucket(planner, obj, expected):
    context = planner.context(planner.to_frenet(STATE), [obj])
    zero = dict.fromkeys(("all_hazards", "pedestrians", "oncoming", "road_users", "hazards"), 0)
    assert _buckets(context) == zero | expected


def test_study_objects_keep_their_buckets(planner):
    van = ObservedObject("hazard", 0, 0.0, 0.0, 110.0, -2.55, 0.0, 0.0, 0.0, 5.2, 2.0, side="right")
    car = ObservedObject("oncoming", 0, 0.0, 0.0, 150.0, 3.5, 9.0, -9.0, 0.0, 4.7, 1.85)
    context = planner.context(planner.to_frenet(STATE), [van, car])
    assert isinstance(context.extras["all_hazards"][0], Hazard)
    assert context.hazards == context.extras["all_hazards"]
    assert context.extras["oncoming"] == (car,)
    (track,) = context.extras["road_users"]
    assert isinstance(track, RoadUserTrack) and track.name == "oncoming" and track.vs_mps == -9.0


def test_the_long_obstacle_pieces_cover_its_footprint(planner):
    context = planner.context(planner.to_frenet(STATE), [Seen("roadBoundary", 60.0, -2.2, 70.0, 0.5)])
    pieces = sorted(context.extras["all_hazards"], key=lambda h: h.s_m)
    assert pieces[0].s_m - 0.5 * pieces[0].length_m == pytest.approx(25.0)
    assert pieces[-1].s_m + 0.5 * pieces[-1].length_m == pytest.approx(95.0)
    assert sum(h.length_m for h in pieces) == pytest.approx(70.0)


@settings(max_examples=60, deadline=None)
@given(kind=st.one_of(st.sampled_from(sorted(ROAD_USER_KINDS)), st.text(max_size=12)),
       s=st.floats(-50.0, 300.0), d=st.floats(-30.0, 30.0), vs=st.floats(-20.0, 20.0),
       vd=st.floats(-3.0, 3.0), parked=st.booleans())
def test_no_kind_name_raises(planner, kind, s, d, vs, vd, parked):
    """Whatever the kind's name, a well-formed object is classified, never refused."""
    obj = Seen(kind, s, d, 2.0, 1.0, vs, vd, parked)
    context = planner.context(planner.to_frenet(STATE), [obj])
    assert sum(_buckets(context).values()) - len(context.hazards) <= 3


def test_a_given_prediction_is_followed_and_the_default_is_constant_velocity(planner):
    path = np.array([[0.0, 60.0, 5.0], [2.0, 60.0, 1.0], [4.0, 60.0, -3.0]])
    moving = Seen("car", 60.0, 5.0, vd_mps=-2.0, vs_mps=1.0, predicted=path)
    context = planner.context(planner.to_frenet(STATE), [moving, Seen("car", 70.0, 0.0, vs_mps=5.0)])
    predicted, constant = context.extras["road_users"]
    s, d = predicted.positions(np.array([1.0, 3.0, 9.0]))
    assert s.tolist() == [60.0, 60.0, 60.0] and d.tolist() == [3.0, -1.0, -3.0]
    s, d = constant.positions(np.array([0.0, 2.0]))
    assert s.tolist() == [70.0, 80.0] and d.tolist() == [0.0, 0.0]
