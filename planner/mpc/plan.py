"""The controller's result, and how far a trajectory leaves an envelope."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np

from constraints import Envelope
from planner.mpc.qp import corridor_over_body
from vehicle import FrenetState, VehicleParams

__all__ = ["BodyDimensions", "Plan", "SolverStatus", "body_lateral_extent", "envelope_violation"]


class SolverStatus(StrEnum):
    """How a QP solve (and so a plan) ended; one vocabulary for every backend and the NMPC.

    A ``str`` enum: it compares equal to, formats as and logs as its value (``"solved"``...).
    """

    SOLVED = "solved"
    """Converged to the requested tolerances."""
    SOLVED_INACCURATE = "solved-inaccurate"
    """OSQP met its tolerances scaled by 10 (a degenerate problem such as a zero-width corridor);
    the plan is used and says so."""
    INFEASIBLE = "infeasible"
    """The solver found the QP primal infeasible."""
    DUAL_INFEASIBLE = "dual-infeasible"
    """The solver found the QP dual infeasible (unbounded)."""
    MAX_ITERATIONS = "max-iterations"
    """The iteration limit was reached."""
    TIME_LIMIT = "time-limit"
    """The per-solve time limit was reached."""
    NON_CONVEX = "non-convex"
    """The solver found the Hessian not positive semidefinite."""
    INTERRUPTED = "interrupted"
    """The solve was interrupted."""
    UNSOLVED = "unsolved"
    """No solve ran, or the solver reported nothing usable."""
    FAILED = "failed"
    """The solver reported success but returned no finite solution, or reported a failure
    without a more specific reason."""
    INVALID_QP_DATA = "invalid-qp-data"
    """The QP had non-finite data (from the curvature function or a state the model cannot
    handle); it was not handed to the solver."""
    SOLVER_ERROR = "solver-error"
    """The solver raised an exception (its type is in the result's ``detail``)."""
    OFF_CORRIDOR = "off-corridor"
    """The state was further outside its corridor than ``MpcSettings.max_off_corridor_m``: no QP
    was solved (a plan from there is no plan); the car brakes with the steering held (the
    distance is in the plan's ``detail``)."""
    OFF_ROAD = "off-road"
    """The ego was further outside its road's frame than ``PlannerSettings.max_off_road_m``
    (set by :class:`planner.Planner`): no QP was solved; the car brakes with the steering held
    (the distance is in the plan's ``detail``)."""

    @property
    def usable(self) -> bool:
        """True when the solution may be used as a plan (solved, or solved inaccurately)."""
        return self in _USABLE  # a set, not the two members looked up on the class each call


_USABLE = frozenset({SolverStatus.SOLVED, SolverStatus.SOLVED_INACCURATE})


@dataclass(frozen=True)
class Plan:
    """A planned trajectory over the horizon (Frenet states, absolute along-road position)."""

    states: np.ndarray
    """Predicted states ``x_0 .. x_N`` (s, d, heading error, speed, steer), shape (N+1, 5)."""
    inputs: np.ndarray
    """Planned inputs ``u_0 .. u_{N-1}`` (acceleration [m/s^2], steering rate [rad/s]), (N, 2)."""
    envelope: Envelope
    """The envelope the plan was made for (after any repair)."""
    slack: np.ndarray
    """Lateral slack per knot, shape (N+1,) [m]: how far the body may leave the corridor
    (0 at knot 0, which is the measured state). For a fallback plan, the measured violation."""
    speed_slack: np.ndarray
    """Speed-band slack per knot, shape (N+1,) [m/s]."""
    status: SolverStatus
    """:attr:`SolverStatus.SOLVED` or ``SOLVED_INACCURATE`` (the plan is used), or why the QP
    failed (``INFEASIBLE``, ``MAX_ITERATIONS``, ``TIME_LIMIT``...; then ``fallback``)."""
    iterations: int
    """QP solver iterations summed over the cycle's SQP iterations (-1 if not reported)."""
    solve_time_s: float
    """Time the QP solver itself took, summed over the cycle [s]."""
    total_time_s: float
    """Wall time of the whole cycle: linearise, assemble, solve, unpack [s]."""
    backend: str
    """Name of the QP backend."""
    fallback: bool
    """True when the QP failed and this is the previous plan shifted or a braking profile."""
    detail: str = ""
    """More about the solve: the exception type of a :attr:`SolverStatus.SOLVER_ERROR`, or
    ``piqp`` when the ``osqp-piqp`` backend handed the QP to PIQP."""
    update_time_s: float = 0.0
    """Time spent handing the cycle's QP values to the solver, summed over the cycle [s]; with
    :attr:`solve_time_s` the solver's share of :attr:`total_time_s`."""

    def __post_init__(self) -> None:
        if type(self.status) is not SolverStatus:
            object.__setattr__(self, "status", SolverStatus(self.status))
        for name in ("states", "inputs", "slack", "speed_slack"):
            value = getattr(self, name)
            # A float array that owns its memory and is read-only cannot change under the plan
            # (the controller hands over its own like this): kept. Anything else is copied.
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                    and value.base is None and not value.flags.writeable):
                value = np.array(value, dtype=float, copy=True)
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    @classmethod
    def _of_own_arrays(cls, states: np.ndarray, inputs: np.ndarray, envelope: Envelope,
                       slack: np.ndarray, speed_slack: np.ndarray, status: SolverStatus,
                       iterations: int, solve_time_s: float, total_time_s: float, backend: str,
                       fallback: bool, detail: str, update_time_s: float) -> Plan:
        """A plan of arrays that are already what ``__post_init__`` makes of them.

        For the controller's per-cycle path: float arrays that own their memory and are
        read-only, and a :class:`SolverStatus`. The fields go straight into the instance dict,
        which is what the frozen dataclass's ``__init__`` does one call per field.
        """
        plan = object.__new__(cls)
        plan.__dict__.update(
            states=states, inputs=inputs, envelope=envelope, slack=slack, speed_slack=speed_slack,
            status=status if type(status) is SolverStatus else SolverStatus(status),
            iterations=iterations, solve_time_s=solve_time_s,
            total_time_s=total_time_s, backend=backend, fallback=fallback, detail=detail,
            update_time_s=update_time_s)
        return plan

    @property
    def first_input(self) -> np.ndarray:
        """The input to apply now, shape (2,)."""
        return self.inputs[0].copy()

    @property
    def horizon_steps(self) -> int:
        """Number of steps N."""
        return int(self.inputs.shape[0])

    @property
    def max_slack_m(self) -> float:
        """Largest lateral slack over the horizon [m]."""
        return float(self.slack.max(initial=0.0))


class BodyDimensions(Protocol):
    """What the body-extent functions read of a car: a :class:`VehicleParams` satisfies it."""

    @property
    def body_front_m(self) -> float:
        """Rear axle to front bumper [m]."""

    @property
    def rear_overhang_m(self) -> float:
        """Rear axle to rear bumper [m]."""

    @property
    def half_width_m(self) -> float:
        """Half the body width [m]."""


def body_lateral_extent(states: np.ndarray, params: BodyDimensions) -> tuple[np.ndarray, np.ndarray]:
    """Rightmost and leftmost lateral offset of the body's four corners, each shape (T,) [m].

    ``states`` needs the columns (s, d, heading error); ``params`` anything with ``body_front_m``,
    ``rear_overhang_m`` and ``half_width_m`` (:class:`BodyDimensions`, e.g. a
    :class:`VehicleParams`).

    Uses the exact (not linearised) corner positions ``d + l sin(psi) +/- w cos(psi)`` for the
    front and rear bumper.

    Parameters
    ----------
    states
        States with the columns (s, d, heading error) first, shape (T, >= 3).
    params
        The body's sizes (front and rear extent from the rear axle, width).
    """
    states = np.atleast_2d(states)
    d, psi = states[:, FrenetState.D], states[:, FrenetState.HEADING_ERROR]
    lon = np.array([params.body_front_m, -params.rear_overhang_m])
    along = d[:, None] + lon[None, :] * np.sin(psi)[:, None]
    across = params.half_width_m * np.cos(psi)[:, None]
    return (along - across).min(axis=1), (along + across).max(axis=1)


def envelope_violation(states: np.ndarray, envelope: Envelope, params: VehicleParams
                       ) -> tuple[np.ndarray, np.ndarray]:
    """How far the body and the speed leave the envelope at each state, both shape (T,).

    The lateral figure [m] is the largest distance by which a corner of the body lies outside
    the tightest corridor over the stretch of road the body covers; the speed figure [m/s] is
    the distance outside the speed band there. Zero where inside.

    Parameters
    ----------
    states
        Frenet states, shape (T, 5) (one state, shape (5,), is taken as T = 1).
    envelope
        The envelope to measure against.
    params
        The vehicle (its body's sizes).
    """
    states = np.atleast_2d(states)
    lo, hi, vlo, vhi = corridor_over_body(envelope, states[:, FrenetState.S], params.rear_overhang_m,
                                          params.body_front_m)
    right, left = body_lateral_extent(states, params)
    lateral = np.maximum(np.maximum(lo - right, left - hi), 0.0)
    speed_now = states[:, FrenetState.SPEED]
    speed = np.maximum(np.maximum(vlo - speed_now, speed_now - vhi), 0.0)
    return lateral, speed
