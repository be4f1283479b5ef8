"""The friction circle and the power limit of CommonRoad's vehicles, in the parameters and the MPC.

References: the closed form of the kinematic model's lateral acceleration, commonroad-vehicle-
models' own ``acceleration_constraints`` and ``parameters_vehicle*``, and the drivability
checker's KS ``trajectory_feasibility`` on a swerve driven by the planner.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from vehicle import VehicleParams

PRESETS = {"ford-escort": 1, "bmw-320i": 2, "vw-vanagon": 3}


@given(speed=st.floats(0.0, 60.0), name=st.sampled_from(sorted(PRESETS)))
def test_steer_limit_gives_the_lateral_acceleration_bound(speed, name):
    p = VehicleParams.preset(name)
    limit = p.steer_limit_rad(speed)
    assert 0.0 < limit <= p.max_steer_rad
    lateral = speed * speed * math.tan(limit) / p.wheelbase_m
    if limit < p.max_steer_rad:  # the bound is the lateral acceleration's
        assert lateral == pytest.approx(p.max_lateral_accel_mps2, rel=1e-9)
    else:
        assert lateral <= p.max_lateral_accel_mps2 * (1 + 1e-9)


def test_the_generic_sedan_keeps_its_steering_limit_at_every_speed():
    p = VehicleParams()
    assert [p.steer_limit_rad(v) for v in (0.0, 10.0, 30.0)] == [p.max_steer_rad] * 3
    assert [p.accel_limit_mps2(v) for v in (0.0, 10.0, 30.0)] == [p.max_accel_mps2] * 3


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_take_commonroads_tyre_and_power_limits(name):
    pytest.importorskip("vehiclemodels", reason="needs commonroad-vehicle-models (the 'commonroad' extra)")
    import importlib

    from vehiclemodels.utils.acceleration_constraints import acceleration_constraints

    number = PRESETS[name]
    ref = getattr(importlib.import_module(f"vehiclemodels.parameters_vehicle{number}"),
                  f"parameters_vehicle{number}")()
    p = VehicleParams.preset(name)
    assert p.friction_accel_mps2 == ref.longitudinal.a_max
    assert p.switching_speed_mps == ref.longitudinal.v_switch
    # the braking and lateral box lies inside the circle
    assert math.hypot(p.max_emergency_decel_mps2, p.max_lateral_accel_mps2) <= ref.longitudinal.a_max
    # below the top speed (there CommonRoad allows none, and the MPC's speed row holds the car)
    for speed in np.linspace(0.5, 0.999 * p.max_speed_mps, 40):
        # CommonRoad clips a request to its limit; the project's bound is never above it.
        assert p.accel_limit_mps2(speed) <= acceleration_constraints(speed, 100.0, ref.longitudinal) + 1e-12
        assert p.accel_limit_mps2(speed) == pytest.approx(
            min(p.max_accel_mps2, acceleration_constraints(speed, 100.0, ref.longitudinal)))


@pytest.mark.parametrize(("fields", "message"), [
    ({"friction_accel_mps2": 9.0, "max_emergency_decel_mps2": 8.0, "max_lateral_accel_mps2": 5.0},
     r"must lie within the friction circle: hypot\(8, 5\) > friction_accel_mps2 = 9 m/s\^2"),
    ({"friction_accel_mps2": 7.0}, r"hypot\(8, inf\) > friction_accel_mps2 = 7"),
    ({"max_lateral_accel_mps2": -1.0}, r"max_lateral_accel_mps2 must lie in \(0, 150\] m/s\^2"),
    ({"switching_speed_mps": 7.0}, r"switching_speed_mps needs a finite friction_accel_mps2"),
])
def test_inconsistent_tyre_limits_are_refused(fields, message):
    with pytest.raises(InvalidInputError, match=message):
        VehicleParams(**fields)


def test_a_planned_swerve_is_ks_feasible_for_commonroads_checker(tmp_path):
    """A car across the lane at 20 m/s: lane keeping swerves into the free lane beside it.

    Without the lateral bound the swerve reaches 11.7 m/s^2, past the BMW's friction circle,
    and CommonRoad's KS check fails; with it, the checker finds every step feasible.
    """
    extra = "(the 'commonroad' extra)"
    pytest.importorskip("commonroad.geometry.shape", reason=f"needs commonroad-io 2024.x {extra}")
    pytest.importorskip("commonroad_dc", reason=f"needs commonroad-drivability-checker {extra}")
    pytest.importorskip("vehiclemodels", reason=f"needs commonroad-vehicle-models {extra}")
    from benchmarks.closed_loop import ClosedLoopSettings, run_episode
    from benchmarks.commonroad_check import check_episode
    from benchmarks.policies import make_policy
    from scenarios import load_scenario
    from tests.scenarios import commonroad_files as cr

    centre = cr.straight()
    lanes = [cr.lane(centre, 1, adjacent_left=2, adjacent_left_same_direction=True),
             cr.lane(centre + np.array([0.0, cr.WIDTH]), 2, adjacent_right=1,
                     adjacent_right_same_direction=True)]
    path = cr.write(tmp_path / "swerve.xml", lanes, [cr.parked(5, 50.0, 0.0)],
                    cr.initial(10.0, 0.0, speed=20.0))
    spec = load_scenario(path)
    bmw = VehicleParams.bmw_320i()
    unbounded = dataclasses.replace(bmw, friction_accel_mps2=math.inf, max_lateral_accel_mps2=math.inf,
                                    switching_speed_mps=math.inf, max_emergency_decel_mps2=11.5)
    feasible = {}
    for label, params in (("bounded", bmw), ("unbounded", unbounded)):
        log = run_episode(spec, make_policy("lane-keeping", params), 0, ClosedLoopSettings(vehicle=params))
        verdict = check_episode(log, spec, params=params)
        assert log.outcome == "goal" and verdict.collision is False and verdict.road_compliant
        states = log.ego_states
        lateral = np.abs(states[:, 3] ** 2 * np.tan(states[:, 4]) / params.wheelbase_m)
        feasible[label] = (verdict.kinematically_feasible, float(lateral.max()))
    assert feasible["unbounded"][0] is False and feasible["unbounded"][1] > bmw.friction_accel_mps2
    # OSQP's stopping test leaves the steering rows about eps_rel x speed (0.02 rad) of play, so
    # the driven peak is above the 5 m/s^2 bound, and well inside the circle.
    assert feasible["bounded"][0] is True and feasible["bounded"][1] < 0.7 * bmw.friction_accel_mps2


def test_an_emergency_stop_on_a_coarse_grid_is_ks_feasible_with_the_input_held_or_a_jerk_limit(tmp_path):
    """A pedestrian steps into the lane of a file on a 0.2 s grid; the ego stops for it.

    With a new command every 0.1 s and no jerk limit (the presets') the braking starts with a
    jump to full deceleration inside one step of the file's grid, which the checker's one input
    per step cannot follow. Holding each command over the file's step (what ``drive`` and
    ``bench commonroad`` do, :func:`benchmarks.closed_loop.file_input_hold_s`) makes every step
    one constant input; a 30 m/s^3 jerk limit keeps the change within a step small instead.
    """
    extra = "(the 'commonroad' extra)"
    pytest.importorskip("commonroad.geometry.shape", reason=f"needs commonroad-io 2024.x {extra}")
    pytest.importorskip("commonroad_dc", reason=f"needs commonroad-drivability-checker {extra}")
    pytest.importorskip("vehiclemodels", reason=f"needs commonroad-vehicle-models {extra}")
    from commonroad.geometry.shape import Circle
    from commonroad.scenario.obstacle import ObstacleType

    from benchmarks.closed_loop import ClosedLoopSettings, file_input_hold_s, run_episode
    from benchmarks.commonroad_check import check_episode
    from benchmarks.policies import make_policy
    from scenarios import load_scenario
    from tests.scenarios import commonroad_files as cr

    steps, dt = 26, 0.2
    # 1.5 m/s across the lane from 3 m right of its centre at x = 55.
    xy = np.column_stack([np.full(steps, 55.0), -3.0 + 1.5 * dt * np.arange(steps)])
    walker = cr.trajectory_obstacle(5, ObstacleType.PEDESTRIAN, Circle(0.3), xy, 0.5 * math.pi, 1.5)
    path = cr.write(tmp_path / "walker.xml", [cr.lane(cr.straight(), 1)], [walker],
                    cr.initial(10.0, 0.0, speed=15.0), dt=dt, goal_steps=(0, 20))
    spec = load_scenario(path)
    assert file_input_hold_s(spec) == pytest.approx(0.2)
    bmw = VehicleParams.bmw_320i()
    jerk = dataclasses.replace(bmw, max_jerk_mps3=30.0)
    results = {}
    for label, params, hold in (("every period", bmw, 0.0), ("jerk limit", jerk, 0.0),
                                ("held", bmw, file_input_hold_s(spec))):
        log = run_episode(spec, make_policy("lane-keeping", params), 0,
                          ClosedLoopSettings(vehicle=params, input_hold_s=hold))
        verdict = check_episode(log, spec, params=params)
        assert log.collision is None and verdict.collision is False
        accel = log.applied_inputs[:-1, 0]
        assert accel.min() < -0.5 * params.max_emergency_decel_mps2  # it did brake hard
        results[label] = (verdict.kinematically_feasible, accel)
    assert results["every period"][0] is False
    assert results["jerk limit"][0] is True
    assert np.abs(np.diff(results["jerk limit"][1])).max() <= jerk.max_jerk_mps3 * 0.1 + 1e-6
    assert results["held"][0] is True
    held = results["held"][1]
    assert np.array_equal(held[0::2][:len(held[1::2])], held[1::2])  # one command per 0.2 s step
