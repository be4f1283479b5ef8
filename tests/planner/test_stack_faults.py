"""Item 7 of the robustness issue: garbage perception and a failing generator do not crash the planner."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.policies import PlannerPolicy
from planner import Planner, default_generators
from planner.stack import OBJECT_RANGES, check_object_ranges
from preempt_base import InvalidInputError
from scenarios import ObservedObject, study_scenario
from vehicle import VehicleParams

SPEC = study_scenario("van-near-uni")
EGO = np.array([20.0, 0.0, 0.0, 10.0, 0.0])


@pytest.fixture(scope="module")
def planner():
    return Planner(SPEC.road, default_generators(VehicleParams(), "rule"))


@pytest.mark.parametrize(("objects", "match"), [
    ([None], r"perceived_objects\[0\]: a NoneType without 'kind'"),
    ([3.5], r"perceived_objects\[0\]: a float without 'kind'"),
    ([{"kind": "hazard", "s_m": 1.0}], r"perceived_objects\[0\]: a dict without 'kind'"),
    (SimpleNamespace(kind="hazard"), "must be a sequence"),
    ({"kind": "hazard"}, "must be a sequence"),
    ([SimpleNamespace(kind="pedestrian", s_m=60.0, d_m=-2.0, vs_mps=0.0, width_m=0.6)],
     r"perceived_objects\[0\] \(pedestrian\): vd_mps must be a number, got nothing"),
    ([SimpleNamespace(kind="pedestrian", s_m=60.0, d_m=-2.0, vs_mps="fast", vd_mps=1.0, width_m=0.6)],
     r"perceived_objects\[0\] \(pedestrian\): vs_mps must be a number, got 'fast'"),
    ([SimpleNamespace(kind="car", s_m=60.0, d_m=0.0, length_m=4.5, width_m=1.8, vs_mps="fast")],
     r"perceived_objects\[0\] \(car\): vs_mps must be a number, got 'fast'"),
    ([SimpleNamespace(kind="car", s_m=60.0, d_m=0.0, length_m=4.5, width_m=1.8, parked="yes")],
     r"perceived_objects\[0\] \(car\): parked must be True or False"),
    ([SimpleNamespace(kind="hazard", s_m=60.0, d_m=float("nan"), length_m=5.0, width_m=2.0)],
     r"perceived_objects\[0\] \(hazard\): d_m must be finite"),
    # An unlisted kind is an unknown obstacle: it needs its position and footprint like any other.
    ([SimpleNamespace(kind="cyclist", s_m=1.0)], r"perceived_objects\[0\] \(cyclist\): d_m must be"),
])
def test_garbage_objects_raise_the_projects_error(planner, objects, match):
    with pytest.raises(InvalidInputError, match=match):
        planner.plan(EGO, objects)


def test_well_formed_objects_still_plan(planner):
    ped = ObservedObject("pedestrian", 0, 113.0, -2.5, 113.0, -2.5, 1.4, 0.0, 1.4, 0.6, 0.6)
    result = planner.plan(EGO, [ped])
    assert not result.degraded and result.failed_generators == {}


def test_a_road_frame_state_that_is_not_finite_gets_the_controllers_message(monkeypatch):
    """The planner hands the controller its own values unchecked only when they are finite."""
    planner = Planner(SPEC.road, default_generators(VehicleParams(), "lane-keeping"))
    # A NaN steering angle: the only part of the state the generators' context does not read.
    monkeypatch.setattr(planner, "to_frenet", lambda state: np.array([20.0, 0.0, 0.0, 10.0, np.nan]))
    with pytest.raises(InvalidInputError, match="state must be finite"):
        planner.plan(EGO, [])


class Flaky:
    """Wraps a generator and raises on every ``every``-th call."""

    def __init__(self, inner, every: int = 10) -> None:
        self.inner = inner
        self.name = inner.name
        self.hard = getattr(inner, "hard", False)
        self.provides_lateral_reference = getattr(inner, "provides_lateral_reference", False)
        self.every = every
        self.calls = 0

    def generate(self, context):
        self.calls += 1
        if self.calls % self.every == 0:
            raise RuntimeError(f"sensor glitch #{self.calls // self.every}")
        return self.inner.generate(context)


def test_closed_loop_with_a_generator_raising_every_tenth_cycle(caplog):
    policy = PlannerPolicy("learned")
    flaky = Flaky(next(g for g in policy.generators if getattr(g, "provides_lateral_reference", False)))
    policy.generators = [flaky if g is flaky.inner else g for g in policy.generators]
    with caplog.at_level(logging.WARNING, logger="planner.stack"):
        log = run_episode(SPEC, policy, 0, ClosedLoopSettings(keep_details=True))
    results = log.extra["steps"]
    degraded = [r for r in results if r.degraded]
    assert flaky.calls == len(results) and len(degraded) == flaky.calls // 10 > 0
    assert all(set(r.failed_generators) == {flaky.name} for r in degraded)
    assert all(r.envelopes[flaky.name] is None for r in degraded)
    assert "sensor glitch" in next(iter(degraded[0].failed_generators.values()))
    assert sum("left out of this cycle" in m for m in caplog.messages) == len(degraded)
    # The rest of the stack kept planning: every cycle has a plan and the car reached its goal.
    assert log.outcome == "goal" and log.collision is None
    assert sum(r.fallback for r in results) <= len(degraded)


# State ranges at the boundary (issue 33) ------------------------------------------------------
MAX_STEER = VehicleParams().max_steer_rad + 0.05


@pytest.mark.parametrize(("index", "value", "match"), [
    (3, -20.0, r"ego_state speed must lie in \[-0\.5, 70\] m/s, got -20 m/s"),
    (3, 80.0, r"ego_state speed must lie in \[-0\.5, 70\] m/s, got 80 m/s"),
    (4, 10.0, rf"ego_state steer must lie in \[{-MAX_STEER:g}, {MAX_STEER:g}\] rad .*got 10 rad"),
    (4, -MAX_STEER - 1e-3, r"ego_state steer must lie in"),
    (0, 2e7, r"ego_state x must lie in \[-1e\+07, 1e\+07\] m, got 2e\+07 m"),
    (1, -2e7, r"ego_state y must lie in \[-1e\+07, 1e\+07\] m"),
    (2, 1e4, r"ego_state heading must lie in \[-1000, 1000\] rad, got 10000 rad"),
])
def test_ego_state_outside_its_range_is_refused_with_the_range(planner, index, value, match):
    state = EGO.copy()
    state[index] = value
    with pytest.raises(InvalidInputError, match=match):
        planner.plan(state, [])


def test_ego_state_at_the_ends_of_its_ranges_is_accepted(planner):
    for state in ([20.0, 0.0, 0.0, -0.5, MAX_STEER - 1e-9], [20.0, 0.0, 7.0, 0.0, -MAX_STEER + 1e-9]):
        planner.reset()
        assert planner.plan(np.array(state), []).plan.states.shape[1] == 5


@pytest.mark.parametrize(("obj", "match"), [
    (SimpleNamespace(kind="hazard", s_m=60.0, d_m=-2.5, length_m=1e12, width_m=2.0),
     r"perceived_objects\[0\] \(hazard\): length_m must lie in \(0, 1000\] m, got 1e\+12 m"),
    (SimpleNamespace(kind="hazard", s_m=60.0, d_m=-2.5, length_m=5.0, width_m=0.0),
     r"\(hazard\): width_m must lie in \(0, 100\] m, got 0 m"),
    (SimpleNamespace(kind="hazard", s_m=60.0, d_m=-1e4, length_m=5.0, width_m=2.0),
     r"\(hazard\): d_m must lie in \[-1000, 1000\] m"),
    (SimpleNamespace(kind="pedestrian", s_m=60.0, d_m=-2.0, vd_mps=100.0, radius_m=0.3),
     r"\(pedestrian\): vd_mps must lie in \[-70, 70\] m/s, got 100 m/s"),
    (SimpleNamespace(kind="pedestrian", s_m=60.0, d_m=-2.0, vd_mps=1.0, radius_m=5.0),
     r"\(pedestrian\): radius_m must lie in \(0, 2\] m"),
    (SimpleNamespace(kind="oncoming", s_m=2e6, d_m=1.75, vs_mps=-9.0, length_m=4.7, width_m=1.9),
     r"\(oncoming\): s_m must lie in \[-1e\+06, 1e\+06\] m"),
    (SimpleNamespace(kind="oncoming", s_m=90.0, d_m=1.75, vs_mps=-100.0, length_m=4.7, width_m=1.9),
     r"\(oncoming\): vs_mps must lie in \[-70, 70\] m/s"),
])
def test_perceived_object_outside_its_range_is_refused(planner, obj, match):
    with pytest.raises(InvalidInputError, match=match):
        planner.plan(EGO, [obj])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(OBJECT_RANGES)), st.floats(-2e6, 2e6, allow_nan=False))
def test_object_range_check_accepts_exactly_its_interval(name, value):
    low, high, _unit = OBJECT_RANGES[name]
    positive = name in ("length_m", "width_m", "radius_m")
    inside = (low < value if positive else low <= value) and value <= high  # the documented interval
    obj = SimpleNamespace(**{name: value})
    if inside:
        check_object_ranges(0, "any", obj)
    else:
        with pytest.raises(InvalidInputError, match=rf"{name} must lie in"):
            check_object_ranges(0, "any", obj)


_FIELDS = ("s_m", "d_m", "length_m", "width_m", "radius_m", "vs_mps", "vd_mps", "heading_rad")
# Every range's ends and just outside them, far outside, NaN and the infinities, and what is not
# a float: an integer, a bool, a NumPy number, a string, nothing.
_ODD_VALUE = st.one_of(
    st.sampled_from([v for low, high, _ in OBJECT_RANGES.values()
                     for v in (low, high, np.nextafter(low, -np.inf), np.nextafter(high, np.inf))]),
    st.floats(-2e6, 2e6), st.floats(allow_nan=True, allow_infinity=True), st.none(),
    st.integers(-5, 5), st.booleans(), st.floats(-10.0, 10.0).map(np.float64), st.just("1.0"))


@settings(max_examples=400, deadline=None)
@given(kind=st.sampled_from(["car", "pedestrian", "hazard", "oncoming", "bus", "wall-of-text"]),
       plain=st.fixed_dictionaries({name: st.floats(0.1, 1.9) for name in _FIELDS}),
       odd=st.dictionaries(st.sampled_from(_FIELDS), _ODD_VALUE, max_size=2),
       parked=st.sampled_from([None, True, False, np.bool_(True), "yes"]),
       absent=st.sets(st.sampled_from(["radius_m", "width_m", "length_m", "heading_rad"])))
def test_the_quick_pass_over_an_objects_fields_accepts_only_what_the_full_checks_accept(
        kind, plain, odd, parked, absent):
    """Objects of plain floats (in every range) with up to two odd fields, some fields absent, of
    any kind: validate_objects accepts them exactly when the full checks do, and refuses them with
    the full checks' message."""
    from planner.stack import OBJECT_FIELDS, _check_object, validate_objects
    from scenarios import road_user_kind

    fields = {name: value for name, value in {**plain, **odd}.items() if name not in absent}
    obj = SimpleNamespace(kind=kind, parked=parked, **fields)
    name = road_user_kind(kind).name
    needed = OBJECT_FIELDS.get(name, OBJECT_FIELDS["default"])
    if name == "pedestrian":
        needed = (*needed, "radius_m" if hasattr(obj, "radius_m") else "width_m")
    try:
        _check_object(0, name, obj, needed)
    except InvalidInputError as error:
        with pytest.raises(InvalidInputError) as refused:
            validate_objects([obj])
        assert str(refused.value) == str(error)
    else:
        assert validate_objects([obj]) == (obj,)


# Off the road's frame or the corridor: brake with the steering held, and say why (issue 34, row 9)
@pytest.mark.parametrize(("x", "y"), [(20.0, 1000.0), (20.0, 1e7), (20.0, -60.0), (1e6, 0.0), (-100.0, 0.0)])
def test_an_ego_off_the_road_brakes_and_says_why(planner, caplog, x, y):
    shapely = pytest.importorskip("shapely")
    road = SPEC.road
    assert road.reference_path.is_straight and road.reference_path.heading(0.0) == 0.0
    planner.reset()
    with caplog.at_level(logging.WARNING, logger="planner.stack"):
        result = planner.plan(np.array([x, y, 0.0, 10.0, 0.0]), [])
    # Independent reference: the distance from the point to the road's rectangle (the straight
    # path runs along +x from the origin; one coordinate at a time is outside here).
    area = shapely.box(0.0, road.right_edge_d_m, road.reference_path.length_m, road.left_edge_d_m)
    distance = area.distance(shapely.Point(x, y))
    assert result.status == "off-road" and result.degraded and result.fallback
    assert result.plan.detail == f"{distance:.3g} m outside the road's frame (limit 5 m)"
    assert np.all(result.plan.inputs[:, 1] == 0.0)  # steering held
    assert result.first_input[0] == -VehicleParams().max_decel_mps2  # braking at once
    assert np.all(np.diff(result.plan.states[:, 3]) <= 0.0) and result.plan.states[-1, 3] == 0.0
    assert any("outside the road's frame" in m for m in caplog.messages)


def test_back_on_the_road_the_planner_plans_again(planner):
    planner.reset()
    assert planner.plan(np.array([20.0, 1000.0, 0.0, 10.0, 0.0]), []).status == "off-road"
    result = planner.plan(EGO, [])
    assert result.status == "solved" and not result.degraded


def test_within_the_stated_distances_the_planner_still_plans(planner):
    planner.reset()
    result = planner.plan(np.array([20.0, SPEC.road.right_edge_d_m - 1.0, 0.0, 5.0, 0.0]), [])
    lower = result.aggregate.at(20.0)[0][0]
    assert 0.0 < lower - result.frenet_state[1] < 5.0  # off the road and the corridor, not far
    assert result.status in ("solved", "solved-inaccurate") and not result.degraded


@pytest.mark.parametrize(("d", "stopped"), [(100.0, True), (-5.2 - 1.75, True), (1.75 + 4.9, False)])
def test_the_mpc_does_not_plan_from_far_outside_its_corridor(d, stopped):
    from constraints import Envelope
    from planner import MpcController, MpcSettings

    mpc = MpcController(VehicleParams(), MpcSettings(horizon_steps=20, jit=False))
    lane = Envelope.constant(-100.0, 1000.0, -1.75, 1.75, 0.0, 20.0)
    plan = mpc.solve(np.array([0.0, d, 0.0, 10.0, 0.0]), lane, 0.0, speed_ref_mps=10.0)
    if stopped:
        assert plan.status == "off-corridor" and plan.fallback
        assert plan.detail == f"{abs(d) - 1.75:.3g} m outside the corridor (limit 5 m)"
        assert np.all(plan.inputs[:, 1] == 0.0) and plan.first_input[0] < 0.0
    else:
        assert plan.status != "off-corridor"
