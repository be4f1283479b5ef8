"""Item 7 of the robustness issue: garbage perception and a failing generator do not crash the planner."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pytest

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.policies import PlannerPolicy
from common import InvalidInputError
from planner import Planner, default_generators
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
    ([SimpleNamespace(kind="pedestrian", s_m=60.0, d_m=-2.0, vd_mps=1.0, width_m=0.6)],
     r"perceived_objects\[0\] \(pedestrian\): vs_mps must be a number, got nothing"),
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
