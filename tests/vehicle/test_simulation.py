"""The plant: saturation, steering lag and input delay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams, simulate

PARAMS = VehicleParams.midsize_sedan()
MODEL = KinematicBicycle(PARAMS)


@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-5, 5)), min_size=1, max_size=40))
def test_saturation_keeps_inputs_and_states_within_limits(commands):
    result = simulate(MODEL, np.array([0, 0, 0, 5.0, 0]), np.array(commands))
    a, rate = result.applied_inputs[:, 0], result.applied_inputs[:, 1]
    assert (a <= PARAMS.max_accel_mps2).all() and (a >= -PARAMS.max_emergency_decel_mps2).all()
    assert (np.abs(rate) <= PARAMS.max_steer_rate_radps).all()
    assert (np.abs(result.states[:, 4]) <= PARAMS.max_steer_rad + 1e-12).all()
    assert (result.states[:, 3] >= 0).all() and (result.states[:, 3] <= PARAMS.max_speed_mps).all()
    # Steering angle changes no faster than the rate limit.
    assert (np.abs(np.diff(result.states[:, 4])) <= PARAMS.max_steer_rate_radps * 0.1 + 1e-12).all()


def test_no_reversing_under_braking():
    result = simulate(MODEL, np.array([0, 0, 0, 2.0, 0]), np.tile([-8.0, 0.0], (20, 1)))
    assert result.states[-1, 3] == 0.0
    assert result.states[-1, 0] == pytest.approx(2.0**2 / (2 * 8.0), rel=1e-9)


def test_unsaturated_plant_matches_the_model():
    x0 = np.array([0, 0, 0.1, 10.0, 0.02])
    commands = np.tile([0.5, 0.05], (10, 1))
    result = simulate(MODEL, x0, commands, PlantSettings(dt_s=0.1, substeps=1))
    x = x0
    for u in commands:
        x = MODEL.step(x, u, 0.1)
    np.testing.assert_allclose(result.states[-1], x, rtol=1e-12)


def test_input_delay_shifts_the_response_by_whole_periods():
    commands = np.zeros((20, 2))
    commands[0] = [2.0, 0.0]
    plain = simulate(MODEL, np.array([0, 0, 0, 5.0, 0]), commands)
    delayed = simulate(MODEL, np.array([0, 0, 0, 5.0, 0]), commands,
                       PlantSettings(input_delay_s=0.3))
    assert delayed.applied_inputs[3, 0] == 2.0 and (delayed.applied_inputs[:3, 0] == 0).all()
    np.testing.assert_allclose(delayed.states[4:, 3], plain.states[1:-3, 3], rtol=1e-12)


def test_steering_lag_is_first_order():
    """A commanded step in steering angle is followed as 1 - exp(-t / tau) while below rate limits."""
    tau = 0.3
    params = VehicleParams(max_steer_rate_radps=5.0)
    model = KinematicBicycle(params)
    settings = PlantSettings(dt_s=0.01, substeps=10, steering_lag_s=tau)
    plant = Plant(model, np.array([0, 0, 0, 5.0, 0]), settings)
    plant.step([0.0, 1.0])  # commanded angle ramps to 0.01 rad within the first period
    angles = [plant.step([0.0, 0.0])[4] for _ in range(100)]
    t = 0.01 * np.arange(2, 102)
    # After the ramp the commanded angle is constant at 0.01 rad.
    expected = 0.01 * (1 - np.exp(-(t - 0.005) / tau))
    np.testing.assert_allclose(angles, expected, atol=2e-4)
    assert math.isclose(angles[-1], 0.01, rel_tol=0.05)


def test_bad_settings_and_commands():
    with pytest.raises(InvalidInputError, match=r"dt_s must lie in \(0, 10\] s"):
        PlantSettings(dt_s=0.0)
    with pytest.raises(InvalidInputError, match=r"substeps must be an integer"):
        PlantSettings(substeps=0)
    with pytest.raises(InvalidInputError, match=r"commands must have shape \(T, 2\)"):
        simulate(MODEL, np.zeros(5), np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match=r"initial_state must be finite"):
        Plant(MODEL, np.array([0, 0, np.nan, 0, 0]))
    plant = Plant(MODEL, np.zeros(5))
    with pytest.raises(InvalidInputError, match=r"command must be finite"):
        plant.step([np.inf, 0.0])
