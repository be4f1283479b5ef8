"""The kinematic single-track (bicycle) model, written once for CasADi and NumPy.

Reference point and conventions
-------------------------------
* The state's position is the middle of the **rear axle**. In the kinematic model the rear
  wheels do not slip, so the velocity at the reference point points along the heading; the
  slip angle at the centre of gravity is ``beta = atan(lr * tan(delta) / wheelbase)`` and is
  not a state (see :meth:`KinematicBicycle.slip_angle_cg`).
* Heading is counter-clockwise from the world +x axis; steering angle ``delta`` is positive
  to the left.
* Inputs are the longitudinal acceleration ``a`` [m/s^2] and the steering rate [rad/s].

Two coordinate forms share one definition of the yaw dynamics:

* Cartesian state ``(x, y, heading, speed, steer)``.
* Road-aligned (Frenet) state ``(s, d, heading_error, speed, steer)`` along a reference path
  with curvature ``kappa(s)``; ``d`` is the lateral offset, positive to the left.

The right-hand sides below only use arithmetic and the functions of an operator namespace,
so the same code yields a CasADi expression (``SX``/``MX``) for the MPC and a NumPy array
(scalar or batched over a trailing axis) for simulation.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum
from types import SimpleNamespace
from typing import Any, Literal

import casadi as ca
import numpy as np

from preempt_base.errors import InvalidInputError
from preempt_base.validation import require_finite_array, require_range
from vehicle.discretization import euler_step, rk4_step
from vehicle.params import VehicleParams
from vehicle.symbolic import Stepper, Symbolic, SymbolicT

__all__ = [
    "CartesianState",
    "FrenetState",
    "Input",
    "KinematicBicycle",
]

Frame = Literal["cartesian", "frenet"]
Method = Literal["rk4", "euler"]
Curvature = float | Callable[[np.ndarray], np.ndarray | float]
"""A path curvature [1/m]: a number, or ``kappa(s)`` of the arc lengths [m] of the states."""


class CartesianState(IntEnum):
    """Indices of the Cartesian state vector."""

    X = 0
    Y = 1
    HEADING = 2
    SPEED = 3
    STEER = 4


class FrenetState(IntEnum):
    """Indices of the road-aligned state vector."""

    S = 0
    D = 1
    HEADING_ERROR = 2
    SPEED = 3
    STEER = 4


class Input(IntEnum):
    """Indices of the input vector."""

    ACCEL = 0
    STEER_RATE = 1


# ``np.array`` stacks scalars and trailing-axis batches alike, and is the cheapest for scalars.
_NUMPY_OPS = SimpleNamespace(sin=np.sin, cos=np.cos, tan=np.tan, stack=np.array)
_CASADI_OPS = SimpleNamespace(sin=ca.sin, cos=ca.cos, tan=ca.tan, stack=lambda xs: ca.vertcat(*xs))


def _cartesian_rhs(x: Any, u: Any, kappa: Any, wheelbase: float, ops: Any) -> Any:
    """Time derivative of the Cartesian state (``kappa`` is unused; kept for one signature)."""
    heading, speed, steer = x[2], x[3], x[4]
    return ops.stack([
        speed * ops.cos(heading),
        speed * ops.sin(heading),
        speed * ops.tan(steer) / wheelbase,
        u[0],
        u[1],
    ])


def _frenet_rhs(x: Any, u: Any, kappa: Any, wheelbase: float, ops: Any) -> Any:
    """Time derivative of the road-aligned state along a path of curvature ``kappa``."""
    d, heading_error, speed, steer = x[1], x[2], x[3], x[4]
    s_dot = speed * ops.cos(heading_error) / (1.0 - kappa * d)
    return ops.stack([
        s_dot,
        speed * ops.sin(heading_error),
        speed * ops.tan(steer) / wheelbase - kappa * s_dot,
        u[0],
        u[1],
    ])


_RHS = {"cartesian": _cartesian_rhs, "frenet": _frenet_rhs}
_STEPPERS = {"rk4": rk4_step, "euler": euler_step}


class KinematicBicycle:
    """Kinematic single-track model with rear-axle reference point.

    Parameters
    ----------
    params
        Vehicle geometry and limits; only the wheelbase enters the dynamics.
    frame
        ``"cartesian"`` or ``"frenet"`` (road-aligned along a reference path).

    Examples
    --------
    >>> import numpy as np
    >>> model = KinematicBicycle(VehicleParams())
    >>> x1 = model.step(np.array([0.0, 0.0, 0.0, 10.0, 0.0]), np.zeros(2), dt_s=0.1)
    >>> round(float(x1[0]), 6)
    1.0
    """

    n_states = 5
    n_inputs = 2

    def __init__(self, params: VehicleParams | None = None, frame: Frame = "cartesian") -> None:
        if frame not in _RHS:
            raise InvalidInputError(f"frame must be one of {sorted(_RHS)}, got {frame!r}")
        self.params = params if params is not None else VehicleParams()
        self.frame: Frame = frame
        self._rhs = _RHS[frame]
        self._function_cache: dict[tuple[str, float, str], ca.Function] = {}

    # NumPy ---------------------------------------------------------------------------------
    def derivative(self, state: np.ndarray, control: np.ndarray, curvature: float = 0.0
                   ) -> np.ndarray:
        """State derivative as a NumPy array; states may be batched along a trailing axis.

        Parameters
        ----------
        state
            State, shape (5,) or (5, n) for n states: Cartesian ``(x, y, heading, speed,
            steer)`` or road-frame ``(s, d, heading_error, speed, steer)`` as the model's
            ``frame`` says [m, rad, m/s].
        control
            Inputs ``(acceleration [m/s^2], steering rate [rad/s])``, shape (2,) or (2, n).
        curvature
            Path curvature at the state [1/m] (road-frame form only).
        """
        return self._rhs(state, control, curvature, self.params.wheelbase_m, _NUMPY_OPS)

    def step(
        self,
        state: np.ndarray,
        control: np.ndarray,
        dt_s: float,
        curvature: Curvature = 0.0,
        method: Method = "rk4",
    ) -> np.ndarray:
        """Advance the state by ``dt_s`` seconds with inputs held constant.

        ``curvature`` is a number or a callable ``kappa(s)``; a callable is evaluated at every
        stage of the integrator (Frenet form only).

        Parameters
        ----------
        state
            State, shape (5,) or (5, n) for n states: Cartesian ``(x, y, heading, speed,
            steer)`` or road-frame ``(s, d, heading_error, speed, steer)`` as the model's
            ``frame`` says [m, rad, m/s].
        control
            Inputs ``(acceleration [m/s^2], steering rate [rad/s])``, shape (2,) or (2, n).
        dt_s
            Step length, in (0, 10] [s].
        curvature
            Path curvature [1/m]; a number, or a callable ``kappa(s)`` evaluated at every stage
            (road-frame form only; the Cartesian form ignores it).
        method
            Integrator: ``"rk4"`` (classical Runge-Kutta) or ``"euler"``.
        """
        require_range("dt_s", dt_s, 0.0, 10.0, unit="s")
        state = require_finite_array("state", state)
        control = require_finite_array("control", control)
        if state.shape[0] != self.n_states or control.shape[0] != self.n_inputs:
            raise InvalidInputError(
                f"state must have {self.n_states} rows and control {self.n_inputs}, got "
                f"{state.shape} and {control.shape}"
            )
        return self.integrate(state, control, dt_s, curvature, self._stepper(method))

    def integrate(
        self,
        state: np.ndarray,
        control: np.ndarray,
        dt_s: float,
        curvature: Curvature,
        stepper: Stepper = rk4_step,
    ) -> np.ndarray:
        """:meth:`step` without argument checks, for hot loops that validated their inputs.

        Parameters
        ----------
        state
            State, shape (5,) or (5, n) for n states: Cartesian ``(x, y, heading, speed,
            steer)`` or road-frame ``(s, d, heading_error, speed, steer)`` as the model's
            ``frame`` says [m, rad, m/s].
        control
            Inputs ``(acceleration [m/s^2], steering rate [rad/s])``, shape (2,) or (2, n).
        dt_s
            Step length [s].
        curvature
            Path curvature [1/m]; a number, or a callable ``kappa(s)`` evaluated at every stage
            (road-frame form only; the Cartesian form ignores it).
        stepper
            One integrator step ``(f, x, u, p, dt) -> x_next`` (:func:`vehicle.rk4_step` or
            :func:`vehicle.euler_step`).
        """
        wheelbase = self.params.wheelbase_m
        if callable(curvature):
            kappa_of_s = curvature

            def rhs(x: np.ndarray, u: np.ndarray, _p: Symbolic | None) -> np.ndarray:
                return self._rhs(x, u, kappa_of_s(x[0]), wheelbase, _NUMPY_OPS)

            return stepper(rhs, state, control, None, dt_s)

        def rhs_const(x: np.ndarray, u: np.ndarray, p: Symbolic | None) -> np.ndarray:
            return self._rhs(x, u, p, wheelbase, _NUMPY_OPS)

        return stepper(rhs_const, state, control, float(curvature), dt_s)

    # CasADi --------------------------------------------------------------------------------
    def derivative_casadi(self, state: SymbolicT, control: SymbolicT,
                          curvature: SymbolicT | float = 0.0) -> SymbolicT:
        """State derivative as a CasADi expression of ``SX``/``MX`` arguments.

        Parameters
        ----------
        state
            State, a CasADi ``SX``/``MX`` of 5 entries in the model's frame.
        control
            Inputs (acceleration, steering rate), a CasADi ``SX``/``MX`` of 2 entries.
        curvature
            Path curvature [1/m], a number or a CasADi symbol (road-frame form only).
        """
        return self._rhs(state, control, curvature, self.params.wheelbase_m, _CASADI_OPS)

    def continuous_function(self) -> ca.Function:
        """CasADi ``Function`` ``(x[5], u[2], kappa) -> xdot[5]``."""
        key = ("continuous", 0.0, "")
        if key not in self._function_cache:
            x, u, p = ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("kappa")
            self._function_cache[key] = ca.Function(
                f"{self.frame}_rhs", [x, u, p], [self.derivative_casadi(x, u, p)],
                ["x", "u", "kappa"], ["xdot"],
            )
        return self._function_cache[key]

    def discrete_function(self, dt_s: float, method: Method = "rk4") -> ca.Function:
        """CasADi ``Function`` ``(x, u, kappa) -> x_next`` over one step, curvature held constant.

        Parameters
        ----------
        dt_s
            Step length [s].
        method
            Integrator: ``"rk4"`` or ``"euler"``.
        """
        return self._discrete(dt_s, method)[0]

    def linearization_function(self, dt_s: float, method: Method = "rk4") -> ca.Function:
        """CasADi ``Function`` ``(x, u, kappa) -> (x_next, A, B)`` with exact Jacobians.

        ``A = d x_next / d x`` and ``B = d x_next / d u`` are differentiated symbolically
        through the integrator, so they are exact for the discrete map.

        Parameters
        ----------
        dt_s
            Step length [s].
        method
            Integrator: ``"rk4"`` or ``"euler"``.
        """
        return self._discrete(dt_s, method)[1]

    def _discrete(self, dt_s: float, method: Method) -> tuple[ca.Function, ca.Function]:
        require_range("dt_s", dt_s, 0.0, 10.0, unit="s")
        stepper = self._stepper(method)
        key = ("discrete", float(dt_s), method)
        if key not in self._function_cache:
            wheelbase = self.params.wheelbase_m
            x, u, p = ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("kappa")

            def rhs(xs: ca.SX, us: ca.SX, ps: Symbolic | None) -> ca.SX:
                return self._rhs(xs, us, ps, wheelbase, _CASADI_OPS)

            x_next = stepper(rhs, x, u, p, float(dt_s))
            self._function_cache[key] = ca.Function(
                f"{self.frame}_{method}", [x, u, p], [x_next], ["x", "u", "kappa"], ["x_next"]
            )
            self._function_cache[("linearization", float(dt_s), method)] = ca.Function(
                f"{self.frame}_{method}_lin", [x, u, p],
                [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)],
                ["x", "u", "kappa"], ["x_next", "A", "B"],
            )
        return (self._function_cache[key],
                self._function_cache[("linearization", float(dt_s), method)])

    # Helpers -------------------------------------------------------------------------------
    @staticmethod
    def _stepper(method: str) -> Stepper:
        try:
            return _STEPPERS[method]
        except KeyError:
            raise InvalidInputError(
                f"method must be one of {sorted(_STEPPERS)}, got {method!r}"
            ) from None

    def slip_angle_cg(self, steer_rad: float | np.ndarray) -> float | np.ndarray:
        """Slip angle at the centre of gravity implied by the steering angle [rad].

        Parameters
        ----------
        steer_rad
            Front-wheel steering angle [rad], a number or an array.
        """
        p = self.params
        return np.arctan(p.lr_m * np.tan(steer_rad) / p.wheelbase_m)

    def turning_radius_m(self, steer_rad: float) -> float:
        """Radius of the circle the rear axle drives at constant steering angle [m].

        Parameters
        ----------
        steer_rad
            Front-wheel steering angle [rad]; zero gives an infinite radius.
        """
        if steer_rad == 0.0:
            return float("inf")
        return self.params.wheelbase_m / abs(float(np.tan(steer_rad)))
