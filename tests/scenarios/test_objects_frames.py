"""Hazards, pedestrians, oncoming cars and the hazard-centric frame."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from scenarios import (
    Hazard,
    OncomingVehicle,
    Pedestrian,
    ReferencePath,
    Road,
    from_hazard_frame,
    hazard_lateral_offset_m,
    to_hazard_frame,
)

ROAD = Road(ReferencePath.straight(200.0))


@pytest.mark.parametrize(("kind", "width"), [("van", 2.0), ("truck", 2.5)])
def test_near_hazard_has_ten_percent_of_its_width_on_the_lane(kind, width):
    h = Hazard.parked(ROAD, 100.0, kind=kind, closeness="near")
    on_lane = h.inner_edge_d_m - ROAD.right_edge_d_m
    assert on_lane == pytest.approx(0.1 * width)
    assert h.width_m == width


@pytest.mark.parametrize("kind", ["van", "truck"])
def test_far_hazard_is_clear_of_the_road(kind):
    h = Hazard.parked(ROAD, 100.0, kind=kind, closeness="far")
    assert h.inner_edge_d_m < ROAD.right_edge_d_m - 0.2


@pytest.mark.parametrize("n_lanes", [1, 2, 3])
@pytest.mark.parametrize(("kind", "width"), [("van", 2.0), ("truck", 2.5)])
def test_left_means_the_left_road_edge(n_lanes, kind, width):
    # On a two-lane street a "left" van stands at the left curb, not in the left lane.
    road = Road(ReferencePath.straight(200.0), n_lanes=n_lanes)
    near = Hazard.parked(road, 100.0, kind=kind, closeness="near", side="left")
    far = Hazard.parked(road, 100.0, kind=kind, closeness="far", side="left")
    assert road.left_edge_d_m - near.inner_edge_d_m == pytest.approx(0.1 * width)
    assert far.inner_edge_d_m == pytest.approx(road.left_edge_d_m + 0.3)
    assert near.d_m == pytest.approx(hazard_lateral_offset_m(road, width, "near", "left"))
    if n_lanes == 1:  # one lane: left and right are mirror images about the lane centre
        assert near.d_m == pytest.approx(-Hazard.parked(road, 100.0, kind=kind, closeness="near").d_m)


def test_footprint_area_and_corners():
    h = Hazard.parked(ROAD, 100.0, kind="truck", closeness="near")
    assert h.footprint(ROAD).area == pytest.approx(9.0 * 2.5)
    corners = h.footprint_frenet()
    assert corners[:, 0].min() == pytest.approx(95.5) and corners[:, 0].max() == pytest.approx(104.5)


@settings(max_examples=50, deadline=None)
@given(s=st.floats(-1e3, 1e3), d=st.floats(-20, 20), hs=st.floats(-1e3, 1e3), hd=st.floats(-10, 10))
def test_hazard_frame_round_trip(s, d, hs, hd):
    h = Hazard(hs, hd)
    x, y = to_hazard_frame(s, d, h)
    assert float(y) == pytest.approx(s - hs, abs=1e-9)  # +y forward
    assert float(x) == pytest.approx(d - hd, abs=1e-9)  # +x left
    s2, d2 = from_hazard_frame(x, y, h)
    assert float(s2) == pytest.approx(s, abs=1e-9) and float(d2) == pytest.approx(d, abs=1e-9)


def test_hazard_frame_is_vectorised():
    h = Hazard(50.0, -2.5)
    x, y = to_hazard_frame(np.array([40.0, 60.0]), np.array([0.0, 1.0]), h)
    np.testing.assert_allclose(y, [-10.0, 10.0])
    np.testing.assert_allclose(x, [2.5, 3.5])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Hazard(10.0, 0.0, closeness="close"), "closeness"),  # type: ignore[arg-type]
        (lambda: Hazard(10.0, 0.0, side="middle"), "side"),  # type: ignore[arg-type]
        (lambda: Hazard(10.0, 0.0, length_m=-1.0), "length_m"),
        (lambda: Hazard(float("nan"), 0.0), "s_m"),
        (lambda: Hazard.parked(ROAD, 10.0, kind="bus"), "no default size"),
        (lambda: Pedestrian(emergence_probability=1.5), "emergence_probability"),
        (lambda: Pedestrian(trigger_tta_s=None, trigger_distance_m=None), "trigger"),
        (lambda: Pedestrian(walking_speed_mps=0.0), "walking_speed_mps"),
        (lambda: OncomingVehicle(100.0, speed_mps=-2.0), "speed_mps"),
        (lambda: OncomingVehicle(100.0, lane=-1), "lane"),
    ],
)
def test_bad_objects_raise(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()
