"""Two-way roads: the free oncoming lane's shift, its allowance, and the gate for two-way roads."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from constraints import ConstraintContext, Envelope, OcclusionSpeedLimitGenerator, OwnLaneAllowanceGenerator
from constraints.context import RoadLayout
from constraints.two_way import (
    FreeOncomingLaneAllowance,
    FreeOncomingLaneGenerator,
    FreeOncomingLaneSettings,
    OnTwoWayRoads,
    WithoutSpeedFloorOnTwoWayRoads,
    free_oncoming_zones,
)
from preempt_base import InvalidInputError

FRONT_M, OVERHANG_M, WIDTH_M = 3.7, 1.0, 1.85
# A 5 m vehicle at s = 100 m: the shift builds up from 97.5 - 3.7 - 2 - 10 = 81.8 m, is full from
# 91.8 m to 102.5 + 1 + 2 = 105.5 m and gone at 115.5 m (rear-axle positions).
ZONE = (81.8, 91.8, 105.5, 115.5)


class Corridor:
    """A stand-in for the learned generator: a fixed corridor over the horizon."""

    name = "learned-hazards"

    def generate(self, context: ConstraintContext) -> Envelope:
        return Envelope.constant(context.ego_s_m, context.s_end_m, -1.0, 1.0, 0.0, np.inf, self.name)


def parked(side: str = "right") -> SimpleNamespace:
    return SimpleNamespace(s_m=100.0, d_m=-2.4 if side == "right" else 2.4, length_m=5.0, width_m=2.0,
                           side=side)


def oncoming(s_m: float, vs_mps: float = -10.0) -> SimpleNamespace:
    return SimpleNamespace(s_m=s_m, d_m=3.5, vs_mps=vs_mps, length_m=4.7, width_m=1.85)


def context(road_type: str = "bi", cars: tuple[SimpleNamespace, ...] = (), side: str = "right"
            ) -> ConstraintContext:
    return ConstraintContext(ego_s_m=60.0, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=10.0,
                             layout=RoadLayout(lane_width_m=3.5, road_type=road_type),
                             hazards=(parked(side),), horizon_s=8.0, extras={"oncoming": cars})


def trapezoid(s: np.ndarray) -> np.ndarray:
    a, b, c, d = ZONE
    return np.clip(np.minimum((s - a) / (b - a), (d - s) / (d - c)), 0.0, 1.0)


def test_the_corridor_moves_over_where_the_oncoming_lane_is_free():
    generator = FreeOncomingLaneGenerator(Corridor(), FRONT_M, OVERHANG_M, WIDTH_M)
    envelope = generator.generate(context())
    s = np.arange(62.0, 135.0, 0.37)
    lo, hi = envelope.lateral_at(s)
    assert lo == pytest.approx(-1.0 + 0.5 * trapezoid(s))
    assert hi == pytest.approx(1.0 + 0.5 * trapezoid(s))
    assert generator.name == "learned-hazards"


@pytest.mark.parametrize(("cars", "free"), [
    ((), True),
    # Reaches the passing stretch (to 115.5 + 3.7 m) 2.8 s from now, inside the pass plus 8 s (13.55 s).
    ((oncoming(150.0),), False),
    # 27.8 s away: free.
    ((oncoming(400.0),), True),
    # Standing in the oncoming lane beside the parked vehicle.
    ((oncoming(110.0, 0.0),), False),
])
def test_an_oncoming_car_in_the_pass_keeps_the_corridor(cars, free):
    ctx = context(cars=cars)
    zones = free_oncoming_zones(ctx, FRONT_M, OVERHANG_M, FreeOncomingLaneSettings())
    assert bool(zones) is free
    lo, _hi = FreeOncomingLaneGenerator(Corridor(), FRONT_M, OVERHANG_M, WIDTH_M).generate(ctx).lateral_at(
        np.array([100.0]))
    assert lo[0] == pytest.approx(-0.5 if free else -1.0)


@pytest.mark.parametrize(("road_type", "side"), [("uni", "right"), ("bi", "left")])
def test_one_way_roads_and_left_vehicles_are_left_alone(road_type, side):
    ctx = context(road_type, side=side)
    assert free_oncoming_zones(ctx, FRONT_M, OVERHANG_M, FreeOncomingLaneSettings()) == []
    lo, hi = FreeOncomingLaneGenerator(Corridor(), FRONT_M, OVERHANG_M, WIDTH_M).generate(ctx).lateral_at(
        np.array([100.0]))
    assert (lo[0], hi[0]) == (-1.0, 1.0)


def test_the_allowance_makes_room_over_the_whole_zone():
    envelope = FreeOncomingLaneAllowance(OwnLaneAllowanceGenerator(), FRONT_M, OVERHANG_M).generate(context())
    _lo, hi = envelope.lateral_at(np.array([70.0, 81.9, 100.0, 115.4, 120.0]))
    # The own lane's left edge (1.75 m) plus the 0.5 m allowance, and 0.5 m more inside the zone.
    assert hi == pytest.approx([2.25, 2.75, 2.75, 2.75, 2.25])


def test_the_allowance_stays_with_oncoming_traffic():
    envelope = FreeOncomingLaneAllowance(OwnLaneAllowanceGenerator(), FRONT_M, OVERHANG_M).generate(
        context(cars=(oncoming(150.0),)))
    assert envelope.lateral_at(np.array([100.0]))[1][0] == pytest.approx(2.25)


def test_the_gate_applies_its_generator_on_two_way_roads_only():
    gate = OnTwoWayRoads(OcclusionSpeedLimitGenerator(FRONT_M), name="phantom-pedestrian")
    assert gate.name == "phantom-pedestrian" and gate.hard is False
    assert gate.generate(context("uni")) is None
    envelope = gate.generate(context("bi"))
    assert envelope is not None and np.isfinite(envelope.speed_upper_mps).any()


class Floored:
    """A stand-in for the learned generator with a speed band of 6-9 m/s."""

    name = "learned-hazards"

    def generate(self, context: ConstraintContext) -> Envelope:
        return Envelope.constant(context.ego_s_m, context.s_end_m, -1.0, 1.0, 6.0, 9.0, self.name)


@pytest.mark.parametrize(("road", "floor"), [("uni", 6.0), ("bi", 0.0)])
def test_the_speed_floor_goes_on_two_way_roads_only(road, floor):
    kept = Floored().generate(context(road))
    envelope = WithoutSpeedFloorOnTwoWayRoads(Floored()).generate(context(road))
    assert envelope.speed_lower_mps == pytest.approx(np.full(envelope.n_knots, floor))
    # Everything else is the inner generator's.
    for field in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_upper_mps"):
        assert np.array_equal(getattr(envelope, field), getattr(kept, field))
    assert envelope.source == kept.source


@pytest.mark.parametrize(("field", "value"), [
    ("extra_offset_m", -0.1), ("ramp_m", 0.0), ("time_margin_s", -1.0), ("min_pass_speed_mps", 0.0),
])
def test_settings_out_of_range_are_refused(field, value):
    with pytest.raises(InvalidInputError, match=field):
        FreeOncomingLaneSettings(**{field: value})
