"""The vehicle's speed-dependent limits as bounds of the QP's existing steering and input rows.

Two limits of CommonRoad's vehicle models depend on the speed (see
:class:`vehicle.VehicleParams`):

* the friction circle: the lateral acceleration ``v^2 tan(delta) / wheelbase`` stays within
  ``max_lateral_accel_mps2``, so the steering angle of knot ``k`` is bounded by
  ``atan(max_lateral_accel_mps2 * wheelbase / v_k^2)`` (and ``max_steer_rad``);
* the power limit: above ``switching_speed_mps`` the forward acceleration of input ``k`` is at
  most ``friction_accel_mps2 * switching_speed_mps / v_k``;
* the jerk limit: the first input's acceleration, the one applied, lies within
  ``max_jerk_mps3 * dt`` of the acceleration applied in the previous cycle. Only the first: a
  bound on every change along the horizon needs rows of its own, and the first input is the
  one the car drives (the next cycle bounds its successor in turn).

Both keep the QP linear: the speed ``v_k`` is the linearisation point's (the current state's
for input 0, the last plan shifted for the others), so each is a box on a variable that already
has one, recomputed every cycle. The plan's speed differs from the linearisation's by what one
cycle moves it (centimetres per second in steady driving), so a bound can be off by that much
at the knots of a speed change. A vehicle without these limits (inf) keeps the constant boxes
and the same QP as before.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vehicle import VehicleParams

__all__ = ["speed_dependent_bounds"]


def speed_dependent_bounds(params: VehicleParams, steer_rows: np.ndarray, accel_rows: np.ndarray,
                           state_speeds: ca.MX, input_speeds: ca.MX, previous_accel: ca.MX,
                           dt_s: float, decel_mps2: float
                           ) -> tuple[list[tuple[np.ndarray, ca.MX]], list[tuple[np.ndarray, ca.MX]]]:
    """Lower and upper bounds of the steering and acceleration rows at the given speeds.

    Parameters
    ----------
    params
        The vehicle.
    steer_rows
        Constraint rows of the steering angle at knots 1..N, shape (N,).
    accel_rows
        Constraint rows of the acceleration inputs 0..N-1, shape (N,).
    state_speeds
        Linearisation speeds at knots 1..N [m/s], an (N, 1) CasADi expression.
    input_speeds
        Linearisation speeds at knots 0..N-1, where each input starts [m/s], (N, 1).
    previous_accel
        The acceleration applied in the previous cycle [m/s^2], a scalar expression.
    dt_s
        The control period [s].
    decel_mps2
        The deceleration the QP allows otherwise (a positive number) [m/s^2].

    Returns
    -------
    tuple
        ``(lower, upper)``: lists of ``(rows, values)`` to write into the QP's bounds.
    """
    lower: list[tuple[np.ndarray, ca.MX]] = []
    upper: list[tuple[np.ndarray, ca.MX]] = []
    if math.isfinite(params.max_lateral_accel_mps2):
        # atan2 keeps a standing car at max_steer_rad (v = 0 gives pi/2).
        steer = ca.fmin(params.max_steer_rad, ca.atan2(params.max_lateral_accel_mps2 * params.wheelbase_m,
                                                       state_speeds * state_speeds))
        lower.append((steer_rows, -steer))
        upper.append((steer_rows, steer))
    accel_upper = ca.MX(ca.DM(np.full(accel_rows.size, params.max_accel_mps2)))
    if math.isfinite(params.switching_speed_mps):
        power = params.friction_accel_mps2 * params.switching_speed_mps / ca.fmax(
            input_speeds, params.switching_speed_mps)
        accel_upper = ca.fmin(params.max_accel_mps2, power)
    if math.isfinite(params.max_jerk_mps3):
        step = params.max_jerk_mps3 * dt_s
        first_upper = ca.fmin(accel_upper[0], previous_accel + step)
        # Never an empty box: after a bad state the previous input may lie outside this one.
        first_lower = ca.fmin(ca.fmax(-decel_mps2, previous_accel - step), first_upper)
        lower.append((accel_rows[:1], first_lower))
        accel_upper = ca.vertcat(first_upper, accel_upper[1:])
    if math.isfinite(params.switching_speed_mps) or math.isfinite(params.max_jerk_mps3):
        upper.append((accel_rows, accel_upper))
    return lower, upper
