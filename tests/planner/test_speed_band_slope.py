"""The speed band linearised along the road (``MpcSettings.speed_band_slope``).

References: finite differences of the corridor over the body (:func:`planner.mpc.qp.corridor_over_body`)
for the rows' coefficients, and, for the closed loop, the band measured at each plan's own
positions (:func:`planner.mpc.plan.envelope_violation`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from constraints import Envelope
from planner.mpc import MpcController, MpcSettings
from planner.mpc.plan import envelope_violation
from planner.mpc.qp import MpcQp, QpLayout, corridor_over_body
from vehicle import VehicleParams

PARAMS = VehicleParams()


def braking_band(stop_m: float = 30.0, decel_mps2: float = 6.0, cap_mps: float = 15.0) -> Envelope:
    """A speed band that falls along the braking curve to a stop line (an emergency stop's)."""
    s = np.concatenate([np.linspace(0.0, stop_m, 61), [stop_m + 0.5, 400.0]])
    upper = np.minimum(np.sqrt(np.maximum(2.0 * decel_mps2 * (stop_m - s), 0.0)), cap_mps)
    return Envelope(s_m=s, lateral_lower_m=np.full(s.size, -1.75), lateral_upper_m=np.full(s.size, 1.75),
                    speed_lower_mps=np.zeros(s.size), speed_upper_mps=upper)


def test_the_upper_speed_rows_are_the_bands_first_order_expansion() -> None:
    settings = dataclasses.replace(MpcSettings(horizon_steps=20), speed_band_slope=True)
    qp = MpcQp(PARAMS, settings)
    lay = QpLayout(20)
    state = np.array([2.0, 0.0, 0.0, 10.0, 0.0])
    x_lin = np.tile(state, (21, 1))
    x_lin[:, 0] = state[0] + 0.9 * np.arange(21)  # 9 m/s along the road, through the falling band
    envelope = braking_band()
    data = qp.update(state, x_lin, np.zeros((20, 2)), 0.0, envelope, 10.0, None, np.zeros(2))
    a = data.A.tocsr()
    s_lin = x_lin[1:, 0]

    def upper(s: np.ndarray) -> np.ndarray:
        return corridor_over_body(envelope, s, PARAMS.rear_overhang_m, PARAMS.body_front_m)[3]

    step = 1e-4
    slope = np.minimum((upper(s_lin + step) - upper(s_lin - step)) / (2 * step), 0.0)
    rows = lay.row_speed + 2 * np.arange(20) + 1
    s_cols = lay.x0 + 5 * np.arange(1, 21)
    coefficient = np.array([a[r, c] for r, c in zip(rows, s_cols, strict=True)])
    # knots whose front end sits on a knot of the band have no derivative; the rest match it
    smooth = np.abs(slope - np.minimum((upper(s_lin + 2 * step) - upper(s_lin)) / (2 * step), 0.0)) < 1e-6
    assert smooth.sum() >= 15
    np.testing.assert_allclose(-coefficient[smooth], slope[smooth], atol=1e-6)
    assert (slope < -0.5).sum() >= 5  # the band falls steeply along most of the horizon
    np.testing.assert_allclose(data.upper[rows][smooth],
                               (upper(s_lin) - slope * (s_lin - state[0]))[smooth], atol=1e-6)


def test_without_the_setting_the_speed_rows_have_no_position_term() -> None:
    plain, sloped = MpcQp(PARAMS, MpcSettings(horizon_steps=20)), MpcQp(
        PARAMS, dataclasses.replace(MpcSettings(horizon_steps=20), speed_band_slope=True))
    assert sloped.A.nnz == plain.A.nnz + 2 * 20


def _stop(slope: bool) -> tuple[np.ndarray, float, int]:
    """The bare closed loop into the braking band: applied accelerations, worst own-position
    excess over the band beyond the plan's slack [m/s], and PIQP hand-overs."""
    settings = dataclasses.replace(MpcSettings.realtime(), speed_band_slope=slope)
    controller, envelope = MpcController(PARAMS, settings), braking_band()
    state = np.array([0.0, 0.0, 0.0, 12.0, 0.0])
    accel, excess, handovers = [], 0.0, 0
    for _ in range(40):
        plan = controller.solve(state, envelope, 0.0, 15.0)
        accel.append(float(plan.inputs[0, 0]))
        excess = max(excess, float(envelope_violation(plan.states, envelope, PARAMS)[1].max()
                                   - plan.speed_slack.max()))
        handovers += plan.detail == "piqp"
        state = plan.states[1].copy()
        if state[3] < 0.05:
            break
    return np.array(accel), excess, handovers


@pytest.mark.parametrize("slope", [False, True])
def test_an_emergency_stops_plans_alternate_without_the_slope_and_not_with_it(slope: bool) -> None:
    accel, excess, handovers = _stop(slope)
    steps = np.diff(accel)
    reversals = int((np.sign(steps[1:]) * np.sign(steps[:-1]) < 0).sum())
    if slope:  # measured: 2 reversals, 0.26 m/s, 2 hand-overs in 39 cycles
        assert reversals <= 4 and excess < 0.5 and handovers <= 5
    else:  # measured: 28 reversals in 38 steps, 9.1 m/s above the band, every cycle to PIQP
        assert reversals >= 15 and excess > 3.0 and handovers >= 30


def test_the_setting_is_a_bool() -> None:
    from preempt_base import InvalidInputError

    with pytest.raises(InvalidInputError, match="speed_band_slope must be True or False, got 1"):
        MpcSettings(speed_band_slope=1)  # type: ignore[arg-type]


@pytest.mark.parametrize("jit", [True, False])
def test_the_speed_check_measures_the_rows_the_qp_holds(jit: bool) -> None:
    """The warm start's check (the direct hand-over's) reads ``v - g s``, as the rows do."""
    settings = dataclasses.replace(MpcSettings(horizon_steps=20, jit=jit), speed_band_slope=True)
    qp, lay = MpcQp(PARAMS, settings), QpLayout(20)
    state = np.array([2.0, 0.0, 0.0, 10.0, 0.0])
    x_lin = np.tile(state, (21, 1))
    x_lin[:, 0] = state[0] + 0.9 * np.arange(21)
    data = qp.update(state, x_lin, np.zeros((20, 2)), 0.0, braking_band(), 10.0, None, np.zeros(2))
    rng = np.random.default_rng(3)
    z = rng.normal(size=lay.n_variables)
    z[lay.x0:lay.u0:5] = 1.1 * np.arange(21) + rng.normal(0.0, 0.3, 21)  # further than linearised
    rows = lay.row_speed + 2 * np.arange(19)
    values = data.A.tocsr() @ z
    expected = max(float(np.max(values[rows + 1] - data.upper[rows + 1])),
                   float(np.max(data.lower[rows] - values[rows])))
    assert qp.speed_rows_violation(z) == pytest.approx(expected, abs=1e-9, rel=0.0)
