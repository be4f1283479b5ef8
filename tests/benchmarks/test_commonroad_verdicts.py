"""CommonRoad's verdicts that are not a plain yes/no: checker errors and who hit whom."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")

from commonroad.geometry.shape import Rectangle
from commonroad.scenario.obstacle import ObstacleType

from benchmarks.closed_loop import ClosedLoopSettings, PolicyStep, run_episode
from benchmarks.collision_attribution import (
    BRAKING_WINDOW_S,
    MAX_DECELERATION_MPS2,
    attribute_contact,
)
from benchmarks.commonroad_check import check_episode
from preempt_base import InvalidInputError
from preempt_cli import main
from scenarios import load_scenario
from tests.scenarios import commonroad_files as cr
from vehicle import VehicleParams

VEHICLE = VehicleParams.bmw_320i()


class Constant:
    """Applies one acceleration [m/s^2] and keeps the wheel straight, whatever it sees."""

    def __init__(self, accel_mps2: float) -> None:
        self.name = f"constant {accel_mps2:g}"
        self._accel = accel_mps2

    def reset(self, spec, seed):
        pass

    def act(self, ego_state, visible_objects, t_s):
        return PolicyStep(command=np.array([self._accel, 0.0]), uses_planner=False)


def _car(obstacle_id: int, x0: float, speed: float, steps: int = 60) -> object:
    """A car driving along +x from ``x0`` at ``speed`` on the lane's centre line."""
    xy = np.column_stack([x0 + speed * 0.1 * np.arange(steps), np.zeros(steps)])
    shape = Rectangle(length=4.5, width=1.8)
    return cr.trajectory_obstacle(obstacle_id, ObstacleType.CAR, shape, xy, 0.0, speed)


def _drive(tmp_path, name, obstacles, policy, speed):
    path = cr.write(tmp_path / f"{name}.xml", [cr.lane(cr.straight(), 1)], obstacles,
                    cr.initial(40.0, 0.0, speed=speed), goal_steps=(0, 50))
    spec = load_scenario(path)
    return spec, run_episode(spec, policy, 0, ClosedLoopSettings(vehicle=VEHICLE))


# ---------------------------------------------------------------- checker errors as verdicts

def test_a_checker_that_raises_on_a_one_state_trajectory_is_a_verdict(tmp_path):
    # A van parked over the ego's start: the episode ends in a collision at t = 0, so the driven
    # trajectory has one state, on which the checker's trajectory_feasibility raises a bare
    # Exception (an IndexError inside it).
    spec, log = _drive(tmp_path, "start-in-van", [cr.parked(5, 42.0, 0.0)], Constant(0.0), 10.0)
    assert log.times_s.size == 1 and log.collision == "hazard"
    verdict = check_episode(log, spec)
    assert verdict.kinematically_feasible is None and not verdict.solution.valid
    assert "ks?" in verdict.solution.failures
    assert verdict.checker_error.startswith("checker error: ks feasibility: Exception: An exception occurred")
    assert "IndexError" in verdict.checker_error
    # The other checks were still judged: the van was hit at once.
    assert verdict.collision is True and verdict.collided_obstacle_ids == (5,)
    assert verdict.road_compliant is True
    assert verdict.as_metrics()["commonroad_checker_error"] == verdict.checker_error


@pytest.mark.parametrize("target,check,verdict_field", [
    ("commonroad_dc.boundary.boundary.create_road_boundary_obstacle", "road boundary", "road_compliant"),
    ("commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch.create_collision_checker",
     "collision", "collision"),
])
def test_each_check_that_raises_leaves_the_others_judged(tmp_path, monkeypatch, target, check, verdict_field):
    spec, log = _drive(tmp_path, "free", [cr.parked(5, 90.0, -4.5)], Constant(0.0), 10.0)
    module, name = target.rsplit(".", 1)

    def broken(*args, **kwargs):
        raise RuntimeError("the checker broke")

    monkeypatch.setattr(module + "." + name, broken)
    verdict = check_episode(log, spec)
    assert verdict.checker_errors == (f"checker error: {check}: RuntimeError: the checker broke",)
    assert getattr(verdict, verdict_field) is None
    others = {"collision": verdict.collision, "road_compliant": verdict.road_compliant}
    del others[verdict_field]
    assert list(others.values()) == [False] if verdict_field == "road_compliant" else [True]
    assert verdict.solution.valid  # the solution checker does not use the broken function


def test_drive_exits_0_and_writes_the_checker_error_in_strict_json(tmp_path, capsys):
    path = cr.write(tmp_path / "start-in-van.xml", [cr.lane(cr.straight(), 1)], [cr.parked(5, 42.0, 0.0)],
                    cr.initial(40.0, 0.0, speed=10.0), goal_steps=(0, 50))
    out = tmp_path / "run"
    code = main(["drive", "--scenario", str(path), "--policy", "lane-keeping", "--out", str(out),
                 "--no-plots", "--no-progress"])
    assert code == 0
    text = (out / "metrics.json").read_text(encoding="utf-8")
    metrics = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in metrics.json"))
    assert metrics["commonroad_checker_error"].startswith("checker error: ks feasibility")
    assert metrics["commonroad_ks_feasible"] is None and metrics["travel_time_s"] is None
    assert "checker error: ks feasibility" in capsys.readouterr().out


# ---------------------------------------------------------------- collision attribution

@pytest.mark.parametrize("case,other,ego_speed,accel,expected", [
    # The ego stands (stopped for something); a recorded car drives into it from behind.
    ("stands", _car(7, 10.0, 10.0), 0.0, 0.0, "hit from behind by car 7"),
    # The ego brakes gently (2 m/s^2) ahead of a faster recorded car.
    ("brakes-gently", _car(7, 25.0, 12.0), 8.0, -2.0, "hit from behind by car 7"),
    # A brake check: 9 m/s^2 from 10 m/s right in front of a follower.
    ("brake-check", _car(7, 29.0, 10.0), 10.0, -9.0, "ego hit car 7"),
    # The ego at 10 m/s drives into a slower car ahead.
    ("rear-ends", _car(7, 55.0, 3.0), 10.0, 0.0, "ego hit car 7"),
])
def test_a_recorded_car_that_drives_into_the_ego_from_behind_is_attributed(tmp_path, case, other, ego_speed,
                                                                          accel, expected):
    spec, log = _drive(tmp_path, case, [other], Constant(accel), ego_speed)
    assert log.collision is not None  # the project's world saw the contact too
    verdict = check_episode(log, spec)
    assert verdict.collision is True and verdict.collided_obstacle_ids == (7,)
    assert verdict.attributions == (expected,)
    assert verdict.collision_caused_by_ego is expected.startswith("ego")
    metrics = verdict.as_metrics()
    assert metrics["commonroad_collision"] is True  # CommonRoad's raw verdict stays
    assert metrics["commonroad_collision_attribution"] == [expected]
    (contact,) = verdict.contacts
    # Independent of the rule's code: the closed-form state of the constant-acceleration ego.
    t = contact.time_s
    start = max(0.0, t - BRAKING_WINDOW_S)
    v = lambda time: max(0.0, ego_speed + accel * time)  # noqa: E731 - the closed form, in one line
    assert contact.ego_deceleration_mps2 == pytest.approx((v(start) - v(t)) / max(t - start, 1e-12),
                                                          abs=0.35)


def test_no_collision_has_no_attribution(tmp_path):
    spec, log = _drive(tmp_path, "ahead", [_car(7, 60.0, 10.0)], Constant(0.0), 10.0)
    verdict = check_episode(log, spec)
    assert verdict.collision is False and verdict.contacts == ()
    assert verdict.collision_caused_by_ego is False


def _ego(speeds, dt=0.1):
    """An ego driving along +x from x = 0 with the given speed profile."""
    speeds = np.asarray(speeds, dtype=float)
    x = np.concatenate([[0.0], np.cumsum(speeds[:-1] * dt)])
    times = dt * np.arange(speeds.size)
    return times, np.column_stack([x, np.zeros_like(x), np.zeros_like(x), speeds, np.zeros_like(x)])


@pytest.mark.parametrize("behind,other_v,decel,hit_from_behind", [
    (-3.0, 5.0, 0.0, True),                         # behind, faster, ego standing
    (-3.0, 5.0, MAX_DECELERATION_MPS2 - 0.1, True),  # braking just within the limit
    (-3.0, 5.0, MAX_DECELERATION_MPS2 + 0.1, False),  # a brake check
    (2.0, 5.0, 0.0, False),                         # the other is ahead of the rear axle
    (-3.0, 0.0, 0.0, False),                        # not closing: the ego backed into it
])
def test_the_rule_against_hand_computed_cases(behind, other_v, decel, hit_from_behind):
    # Ego decelerating uniformly over 2 s, from a speed that keeps it positive.
    v0 = 1.0 + 2.0 * decel
    times, states = _ego(v0 - decel * 0.1 * np.arange(21))
    x_end = float(states[-1, 0])
    contact = attribute_contact(7, "car", 2.0, times, states, (x_end + behind, 0.0), (other_v, 0.0))
    assert contact.behind_m == pytest.approx(behind)
    assert contact.closing_mps == pytest.approx(other_v - 1.0)
    assert contact.ego_deceleration_mps2 == pytest.approx(decel)
    assert contact.hit_from_behind is hit_from_behind
    assert contact.verdict == ("hit from behind by car 7" if hit_from_behind else "ego hit car 7")


def test_the_rule_needs_a_velocity_and_a_time_within_the_episode():
    times, states = _ego(np.ones(11))
    assert attribute_contact(3, "pedestrian", 1.0, times, states, (-2.0, 0.0), None).caused_by_ego
    with pytest.raises(InvalidInputError, match=r"time_s 5.0 lies outside the episode \[0.0, 1.0\] s"):
        attribute_contact(3, "car", 5.0, times, states, (-2.0, 0.0), (3.0, 0.0))
    with pytest.raises(InvalidInputError, match=r"the same n"):
        attribute_contact(3, "car", 0.5, times, states[:5], (-2.0, 0.0), (3.0, 0.0))
    assert math.isnan(attribute_contact(3, "car", 0.5, times, states, (-2.0, 0.0), None).closing_mps)
