"""The nonlinear MPC keeps the vehicle's speed-dependent limits, exactly, at its plan's speeds.

The references: the closed forms of the limits (``VehicleParams.steer_limit_rad`` and
``accel_limit_mps2``), evaluated on the plan's own states; each test also runs the same problem
without the limit, to show that it binds there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from constraints import Envelope
from planner.mpc import MpcController, MpcSettings, NonlinearMpc
from vehicle import VehicleParams

BMW = VehicleParams.bmw_320i()
SETTINGS = MpcSettings(horizon_steps=20)


def corridor(s_m: np.ndarray, lower_m: np.ndarray, upper_m: np.ndarray, speed_upper_mps: float = 50.0
             ) -> Envelope:
    return Envelope(s_m=s_m, lateral_lower_m=lower_m, lateral_upper_m=upper_m,
                    speed_lower_mps=np.zeros_like(s_m), speed_upper_mps=np.full_like(s_m, speed_upper_mps))


def swerve() -> Envelope:
    """The ego lane closed from 25 m ahead on; the lane to the left is open."""
    s = np.array([0.0, 24.9, 25.0, 400.0])
    return corridor(s, np.array([-1.75, -1.75, 1.85, 1.85]), np.full(4, 5.25))


def lateral_accel(params: VehicleParams, states: np.ndarray) -> np.ndarray:
    return states[:, 3] ** 2 * np.tan(states[:, 4]) / params.wheelbase_m


def test_the_friction_circle_bounds_a_swerve_at_20_mps() -> None:
    unbounded = dataclasses.replace(BMW, friction_accel_mps2=math.inf, max_lateral_accel_mps2=math.inf,
                                    switching_speed_mps=math.inf, max_emergency_decel_mps2=11.5)
    state = np.array([0.0, 0.0, 0.0, 20.0, 0.0])
    peaks = {}
    for label, params in (("bounded", BMW), ("unbounded", unbounded)):
        plan = NonlinearMpc(params, SETTINGS).solve(state, swerve(), 0.0, 20.0)
        assert plan.status == "solved" and not plan.fallback
        peaks[label] = float(np.abs(lateral_accel(params, plan.states)).max())
    assert peaks["unbounded"] > 1.5 * BMW.max_lateral_accel_mps2
    assert peaks["bounded"] <= BMW.max_lateral_accel_mps2 + 1e-6
    assert peaks["bounded"] > 0.99 * BMW.max_lateral_accel_mps2  # it swerves as hard as allowed


def test_the_power_limit_bounds_the_acceleration_above_the_switching_speed() -> None:
    # At 35 m/s the BMW's power allows 11.5 * 7.319 / 35 = 2.4 m/s^2, below its 3 m/s^2.
    open_road = corridor(np.array([0.0, 2000.0]), np.full(2, -1.75), np.full(2, 1.75))
    state = np.array([0.0, 0.0, 0.0, 35.0, 0.0])
    no_power = dataclasses.replace(BMW, switching_speed_mps=math.inf)
    first = {}
    for label, params in (("bounded", BMW), ("unbounded", no_power)):
        plan = NonlinearMpc(params, SETTINGS).solve(state, open_road, 0.0, 45.0)
        assert plan.status == "solved"
        accel, speeds = plan.inputs[:, 0], plan.states[:-1, 3]
        limit = np.array([BMW.accel_limit_mps2(float(v)) for v in speeds])
        first[label] = float(accel[0])
        if label == "bounded":
            assert (accel <= limit + 1e-6).all()
    assert first["unbounded"] == pytest.approx(BMW.max_accel_mps2, abs=1e-3)
    assert first["bounded"] == pytest.approx(BMW.accel_limit_mps2(35.0), abs=1e-3)


def test_the_jerk_limit_holds_the_first_input_near_the_last_one() -> None:
    # The speed band drops to 5 m/s ahead: the plan wants full braking at once.
    s = np.array([0.0, 400.0])
    slow = Envelope(s_m=s, lateral_lower_m=np.full(2, -1.75), lateral_upper_m=np.full(2, 1.75),
                    speed_lower_mps=np.zeros(2), speed_upper_mps=np.full(2, 5.0))
    state = np.array([0.0, 0.0, 0.0, 15.0, 0.0])
    jerky = dataclasses.replace(BMW, max_jerk_mps3=30.0)
    step = jerky.max_jerk_mps3 * SETTINGS.dt_s
    free = NonlinearMpc(BMW, SETTINGS).solve(state, slow, 0.0, 5.0)
    assert free.inputs[0, 0] < -2.0 * step  # it would brake harder than the limit allows
    nmpc = NonlinearMpc(jerky, SETTINGS)
    applied = [0.0]
    for _ in range(4):
        plan = nmpc.solve(state, slow, 0.0, 5.0)
        assert plan.status == "solved"
        applied.append(float(plan.inputs[0, 0]))
        state = plan.states[1].copy()
        state[0] = 0.0
    assert np.abs(np.diff(applied)).max() <= step + 1e-6
    assert applied[1] == pytest.approx(-step, abs=1e-4)


def test_the_nonlinear_and_the_quadratic_mpc_swerve_alike_under_the_limits() -> None:
    """The same swerve from the QP (limits at its linearisation's speeds) and the NMPC (exact).

    Measured: the QP's plan (PIQP, its cold start's rounds) reaches 5.017 m/s^2 where the NMPC's
    stays at 5.0, and the paths differ by 1.5 cm.
    """
    state = np.array([0.0, 0.0, 0.0, 20.0, 0.0])
    qp = MpcController(BMW, dataclasses.replace(SETTINGS, backend="piqp"))
    qp_plan = qp.solve(state, swerve(), 0.0, 20.0)
    nmpc_plan = NonlinearMpc(BMW, SETTINGS).solve(state, swerve(), 0.0, 20.0)
    assert np.abs(lateral_accel(BMW, nmpc_plan.states)).max() <= BMW.max_lateral_accel_mps2 + 1e-6
    assert np.abs(lateral_accel(BMW, qp_plan.states)).max() <= 1.01 * BMW.max_lateral_accel_mps2
    np.testing.assert_allclose(qp_plan.states[:, 1], nmpc_plan.states[:, 1], atol=0.03)
