"""Static obstacles on the road: a corridor through the free gap, or a stop before them."""

from __future__ import annotations

import numpy as np
import pytest

from constraints import ConstraintContext, RoadLayout, StaticObstacleGenerator
from scenarios import Hazard

BODY_FRONT, REAR, WIDTH = 3.5, 1.0, 1.8


def _context(*hazards, n_lanes=2, ego_s=50.0, speed=10.0):
    return ConstraintContext(ego_s_m=ego_s, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=speed,
                             layout=RoadLayout(lane_width_m=3.5, n_lanes=n_lanes),
                             extras={"all_hazards": tuple(hazards)})


def _generator():
    return StaticObstacleGenerator(BODY_FRONT, REAR, WIDTH)


@pytest.mark.parametrize("closeness", ["near", "far"])
def test_a_study_hazard_leaves_the_lane_corridor_untouched(closeness):
    road_hazard = Hazard(80.0, -2.55 if closeness == "near" else -3.05, 5.2, 2.0)
    envelope = _generator().generate(_context(road_hazard))
    if envelope is None:
        return
    lo, hi, _vlo, vhi = envelope.at(np.linspace(50.0, 120.0, 200))
    # A body on the lane centre (-0.9 ... 0.9) stays inside every bound.
    assert np.all(lo <= -0.5 * WIDTH) and np.all(hi >= 0.5 * WIDTH) and np.all(np.isinf(vhi))


@pytest.mark.parametrize(("d", "expected_gap"), [
    (0.3, (1.3 + 0.3, 5.25 - 0.2)),  # across the lane centre: pass in the left lane
    (-1.0, (0.0 + 0.3, 5.25 - 0.2)),  # covering the right half: pass left of it
])
def test_a_car_in_the_lane_is_passed_through_the_free_gap(d, expected_gap):
    car = Hazard(80.0, d, 4.5, 2.0)
    envelope = _generator().generate(_context(car))
    zone = np.linspace(80.0 - 2.25 - BODY_FRONT - 0.9, 80.0 + 2.25 + REAR + 0.9, 30)
    lo, hi, _vlo, vhi = envelope.at(zone)
    np.testing.assert_allclose(lo, expected_gap[0], atol=1e-9)
    np.testing.assert_allclose(hi, expected_gap[1], atol=1e-9)
    assert np.all(np.isinf(vhi))
    # Far from the zone nothing is bounded.
    lo_far, hi_far, _, _ = envelope.at(np.array([55.0]))
    assert np.isinf(lo_far[0]) and np.isinf(hi_far[0])


def test_two_cars_narrowing_both_lanes_leave_the_gap_between_them():
    right, left = Hazard(80.0, -1.0, 4.0, 2.5), Hazard(80.0, 4.0, 4.0, 2.5)
    envelope = _generator().generate(_context(right, left))
    lo, hi, _, _ = envelope.at(np.array([80.0]))
    assert lo[0] == pytest.approx(0.25 + 0.3) and hi[0] == pytest.approx(2.75 - 0.3)


def test_a_blocked_road_stops_the_car_before_the_obstacle():
    wall = Hazard(80.0, 0.0, 2.0, 3.2)
    envelope = _generator().generate(_context(wall, n_lanes=1))
    stop = 80.0 - 1.0 - BODY_FRONT - 1.0 - 1.0
    _lo, _hi, _vlo, vhi = envelope.at(np.array([stop - 8.0, stop, stop + 1.0]))
    # Linear between knots, the bound lies on or below the braking profile (the safe side).
    assert 0.9 * np.sqrt(2 * 4.0 * 8.0) <= vhi[0] <= np.sqrt(2 * 4.0 * 8.0)
    assert vhi[1] == pytest.approx(0.0)
    assert vhi[2] == 0.0


def test_hazards_behind_or_off_the_road_do_not_apply():
    behind = Hazard(30.0, 0.0, 4.0, 2.0)
    curb = Hazard(80.0, -4.5, 4.0, 2.0)
    assert _generator().generate(_context(behind, curb)) is None


def test_the_planner_hands_a_car_across_the_lane_centre_to_this_generator_only():
    from planner import Planner, default_generators
    from scenarios import ObservedObject, ReferencePath, Road
    from vehicle import VehicleParams

    def seen(s, d, side):
        return ObservedObject("hazard", 0, s, d, s, d, 0.0, 0.0, 0.0, 4.0, 2.5, side)

    params = VehicleParams()
    planner = Planner(Road(ReferencePath.straight(200.0)), default_generators(params, "learned"), params)
    ego = np.array([50.0, 0.0, 0.0, 10.0, 0.0])
    beside = seen(65.0, -2.5, "right")  # a study-like hazard beside the lane
    blocking, next_to_it = seen(90.0, -1.0, "right"), seen(90.0, 4.0, "left")
    context = planner.context(ego, [beside, blocking, next_to_it])
    assert [h.s_m for h in context.hazards] == [65.0]
    assert len(context.extras["all_hazards"]) == 3
    envelope = planner.plan(ego, [beside, blocking, next_to_it]).envelopes["static-obstacles"]
    lo, hi, _, _ = envelope.at(np.array([90.0]))
    assert lo[0] == pytest.approx(0.25 + 0.3) and hi[0] == pytest.approx(2.75 - 0.3)


def test_a_hazard_with_a_nan_position_gets_the_envelopes_message():
    """A broken perception estimate is reported by name, not passed on as a NaN knot."""
    from types import SimpleNamespace

    from preempt_base import InvalidInputError

    broken = SimpleNamespace(s_m=float("nan"), d_m=0.0, length_m=4.5, width_m=2.0, side="right")
    with pytest.raises(InvalidInputError, match="s_m contains NaN"):
        _generator().generate(_context(broken))
