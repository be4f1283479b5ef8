"""The real-time-iteration MPC: linearise around the shifted last plan, solve one sparse QP."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from constraints import Envelope, repair_envelope
from planner.mpc.backends import (
    QpBackend,
    QpSolution,
    check_backend_name,
    make_backend,
)
from planner.mpc.plan import Plan, SolverStatus, envelope_violation
from planner.mpc.qp import NU, NX, MpcQp, QpData
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError, SolverError
from preempt_base.validation import require_finite_array, require_range
from vehicle import FrenetState, Input, KinematicBicycle, VehicleParams

__all__ = ["MpcController", "checked_envelope", "coasting_function", "limited_rollout"]

Curvature = float | Callable[[np.ndarray], np.ndarray]

_S, _D, _PSI, _V, _STEER = (FrenetState.S, FrenetState.D, FrenetState.HEADING_ERROR,
                            FrenetState.SPEED, FrenetState.STEER)

_MAX_SPEED_REFERENCE_MPS = 150.0  # the highest speed reference solve() accepts [m/s]

# How far the measured state may be from the previous plan's prediction for that plan to be a
# trusted linearisation point and warm start (s, d, heading error, speed, steer). Beyond it the
# plan came from a state that was wrong (a glitch, a reset of the localisation) or the car did
# something else; the next cycle then starts cold from the measured state at once, instead of
# failing for a horizon's worth of cycles around a trajectory that no longer exists.
_TRUST_RADIUS = (10.0, 1.0, 0.35, 3.0, 0.15)


def limited_rollout(model: KinematicBicycle, state: np.ndarray, inputs: np.ndarray, dt_s: float,
                    curvature: Curvature) -> np.ndarray:
    """Nonlinear (RK4) rollout of ``inputs`` from ``state``, shape (T+1, 5).

    Like the plant it neither reverses (braking stops at standstill) nor steers past the
    steering-angle limit.

    Parameters
    ----------
    model
        The kinematic bicycle (road-frame form).
    state
        The Frenet state ``(s [m], d [m], heading error [rad], speed [m/s], steer [rad])``, shape
        (5,).
    inputs
        Inputs (acceleration [m/s^2], steering rate [rad/s]), shape (T, 2).
    dt_s
        Step length [s].
    curvature
        Reference-path curvature: a number or a vectorised ``kappa(s)`` [1/m].
    """
    p = model.params
    states = np.empty((inputs.shape[0] + 1, NX))
    states[0] = state
    x = np.asarray(state, float).copy()
    for k, u in enumerate(inputs):
        speed, steer = x[_V], x[_STEER]
        accel = float(u[Input.ACCEL])
        accel = max(accel, -speed / dt_s) if speed > 0.0 else max(accel, 0.0)
        rate = min(max(float(u[Input.STEER_RATE]), (-p.max_steer_rad - steer) / dt_s),
                   (p.max_steer_rad - steer) / dt_s)
        x = model.integrate(x, np.array([accel, rate]), dt_s, curvature)
        x[_V] = max(x[_V], 0.0)
        states[k + 1] = x
    return states


def coasting_function(model: KinematicBicycle, horizon_steps: int, dt_s: float) -> ca.Function:
    """CasADi function ``(state, kappa) -> states`` of the car coasting for ``horizon_steps``.

    Zero inputs under a constant curvature, shape (N+1, 5): the same RK4 steps as
    :func:`limited_rollout` of zero inputs, and its result while the speed is not negative and
    the steering angle within its limit (then neither limit acts). One call takes about 27 us
    at N = 50, the Python rollout about 740 us; it is the linearisation point of every cold
    start, the first cycle of each episode among them.

    Parameters
    ----------
    model
        The kinematic bicycle (road-frame form).
    horizon_steps
        Number of steps N.
    dt_s
        Step length [s].
    """
    step = model.discrete_function(dt_s)
    state, kappa = ca.SX.sym("state", NX), ca.SX.sym("kappa")
    states = step.mapaccum(horizon_steps)(state, ca.DM.zeros(NU, horizon_steps),
                                          ca.repmat(kappa, 1, horizon_steps))
    return ca.Function(f"coasting_{horizon_steps}", [state, kappa], [ca.horzcat(state, states).T])


def checked_envelope(envelope: Envelope) -> Envelope:
    """An envelope fit for a solver: crossed bounds repaired by the project's one rule.

    The rule is :func:`constraints.repair_envelope` (the aggregator's: a crossed lateral pair
    becomes the corridor between the two conflicting bounds, a crossed speed band drops to its
    upper bound); repaired envelopes carry :attr:`~constraints.EnvelopeFlag.REPAIRED`. An
    :class:`~constraints.Envelope` never holds NaN (it refuses them when built).

    Parameters
    ----------
    envelope
        The envelope to check (and repair when crossed).
    """
    if not isinstance(envelope, Envelope):
        raise InvalidInputError(f"envelope must be a constraints.Envelope, got {type(envelope).__name__}")
    return repair_envelope(envelope)


class MpcController:
    """Kinematic-bicycle MPC with the envelope as soft box constraints.

    Each :meth:`solve` linearises the Frenet model around the previous plan shifted by one step
    (real-time iteration), solves one sparse QP (or ``sqp_iterations`` of them) and returns a
    :class:`Plan`. A failed solve never raises: it returns the previous plan shifted or, without
    one, a braking profile, with the solver's status.

    Parameters
    ----------
    params
        Vehicle geometry and limits.
    settings
        Horizon, weights and backend; defaults to :class:`MpcSettings` ().

    Notes
    -----
    **Threads.** :meth:`solve` and :meth:`reset` hold the controller's lock: one controller
    called from several threads solves one QP at a time (OSQP's workspace is not reentrant;
    unguarded, two threads corrupt its memory or mix their QPs' data), each solve exactly as
    from one thread in the same order. Separate controllers in separate threads run in
    parallel, each with its own QP data and solver workspace.

    Examples
    --------
    >>> import numpy as np
    >>> from constraints import Envelope
    >>> from vehicle import VehicleParams
    >>> mpc = MpcController(VehicleParams(), MpcSettings(horizon_steps=20, jit=False))
    >>> plan = mpc.solve(np.array([0.0, 0.0, 0.0, 10.0, 0.0]), Envelope.unbounded(0.0, 300.0),
    ...                  0.0, speed_ref_mps=10.0)
    >>> str(plan.status), plan.states.shape
    ('solved', (21, 5))
    """

    def __init__(self, params: VehicleParams | None = None, settings: MpcSettings | None = None
                 ) -> None:
        self._lock = threading.Lock()  # see Notes: the warm start and workspace are per call
        self.params = params if params is not None else VehicleParams()
        self.settings = settings if settings is not None else MpcSettings()
        self.qp = MpcQp(self.params, self.settings)
        self.layout = self.qp.layout
        self._backend: QpBackend | None = None
        self._backend_name = self.settings.backend
        self.qp_capture: Callable[[QpData, np.ndarray | None, np.ndarray | None], None] | None = None
        """Called with every QP and its warm start (primal, dual) just before it is solved: a
        hook to capture the closed loop's QPs (``benchmarks.solver_timing`` keeps hard ones)."""
        # Fail early on an unknown backend name, before the first closed-loop cycle.
        check_backend_name(self._backend_name)
        self._coast = coasting_function(self.qp.model, self.layout.N, self.settings.dt_s)
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan, and set up a new solver.

        A new set-up, not :meth:`QpBackend.restart`: an episode after a reset then runs bit for
        bit as it would with a new controller (a restarted OSQP differs from a fresh one in the
        last bits, which a closed loop can grow into centimetres). The set-up (about 1 ms for
        OSQP at N = 50, as much again for PIQP) happens here, on a nominal QP of the same
        sparsity, so that the first cycle of an episode only updates the values like any other;
        if it fails, the first solve sets the solver up instead.
        """
        with self._lock:
            self._reset()

    def _reset(self) -> None:
        self._plan: Plan | None = None
        self._dual: np.ndarray | None = None
        self._fallback_age = 0
        self._backend = None
        with contextlib.suppress(SolverError):
            self._backend = make_backend(self._backend_name, self.settings, self._nominal_qp())

    def _nominal_qp(self) -> QpData:
        """A QP of this controller's sparsity: coasting at 10 m/s along a straight 3.5 m lane.

        Every corridor and speed row bounded, which PIQP's set-up wants (it warns about rows
        without a finite bound).
        """
        state = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
        x_lin, u_lin = self._coasting(state, 0.0), np.zeros((self.layout.N, NU))
        lane = Envelope.constant(-100.0, 1000.0, -1.75, 1.75, 0.0, 20.0, source="nominal")
        return self.qp.update(state, x_lin, u_lin, 0.0, lane, 10.0, None, np.zeros(NU))

    @property
    def backend_name(self) -> str:
        """Name of the QP backend in use."""
        return self._backend_name

    @property
    def previous_plan(self) -> Plan | None:
        """The plan of the last cycle (None after :meth:`reset`); read-only."""
        return self._plan

    # The cycle -----------------------------------------------------------------------------
    def solve(
        self,
        state: np.ndarray,
        envelope: Envelope,
        curvature: Curvature = 0.0,
        speed_ref_mps: float = 10.0,
        lateral_ref_m: float | np.ndarray | None = None,
    ) -> Plan:
        """Plan from ``state`` through ``envelope``.

        Parameters
        ----------
        state
            Frenet state (s [m], d [m], heading error [rad], speed [m/s], steer [rad]), (5,).
        envelope
            Corridor for the body and speed band along ``s``.
        curvature
            Reference-path curvature: a number or a vectorised ``kappa(s)`` [1/m].
        speed_ref_mps
            Desired speed [m/s] (clipped into the envelope's speed band per knot).
        lateral_ref_m
            Lateral reference for the rear-axle point, scalar or per knot (N+1,) [m]; None uses
            the setting (envelope centre or preferred offset). Clipped into the corridor.

        Returns
        -------
        Plan
            Never raises for a solver failure; ``plan.fallback`` tells.
        """
        start = time.perf_counter()
        state = require_finite_array("state", state, (NX,)).astype(float, copy=True)
        speed_ref_mps = require_range("speed_ref_mps", speed_ref_mps, 0.0, _MAX_SPEED_REFERENCE_MPS,
                                      low_inclusive=True, unit="m/s")
        if lateral_ref_m is not None:
            lateral_ref_m = require_finite_array("lateral_ref_m", lateral_ref_m)
            if lateral_ref_m.ndim and lateral_ref_m.shape != (self.layout.N + 1,):
                raise InvalidInputError(
                    f"lateral_ref_m must be a number or have shape ({self.layout.N + 1},), got "
                    f"{lateral_ref_m.shape}"
                )
        if not callable(curvature):
            curvature = float(curvature)
        return self.solve_prepared(state, checked_envelope(envelope), curvature, speed_ref_mps,
                                   lateral_ref_m, start)

    def solve_prepared(self, state: np.ndarray, envelope: Envelope, curvature: Curvature,
                       speed_ref_mps: float, lateral_ref_m: np.ndarray | None,
                       start: float | None = None) -> Plan:
        """:meth:`solve` for arguments that already are what its checks make of them.

        For a caller that builds its arguments checked every cycle (the checks cost about
        10 us a cycle), as :class:`planner.Planner` does. Nothing is checked here: passing
        anything else is undefined.

        Parameters
        ----------
        state
            A finite float array (5,), the Frenet state (read, never written).
        envelope
            A valid :class:`constraints.Envelope` (every envelope is, once built).
        curvature
            A float or a vectorised ``kappa(s)`` [1/m].
        speed_ref_mps
            The desired speed, in [0, 150] m/s.
        lateral_ref_m
            None, or a finite float array (N+1,) [m].
        start
            ``time.perf_counter()`` at the start of the cycle, for the plan's total time; None
            takes it now.
        """
        if start is None:
            start = time.perf_counter()
        with self._lock:
            return self._solve_locked(state, envelope, curvature, speed_ref_mps, lateral_ref_m, start)

    def _solve_locked(self, state: np.ndarray, envelope: Envelope, curvature: Curvature,
                      speed_ref_mps: float, lateral_ref_m: np.ndarray | None, start: float) -> Plan:
        """:meth:`solve_prepared` under the controller's lock."""
        outside = self._outside_corridor_m(state, envelope)
        if outside > self.settings.max_off_corridor_m:
            return self._stop(state, envelope, curvature, SolverStatus.OFF_CORRIDOR,
                              f"{outside:.3g} m outside the corridor (limit "
                              f"{self.settings.max_off_corridor_m:g} m)", start)
        trusted = self._trusted(state)
        if not trusted and self._plan is not None:
            # A cold start needs a clean solver too: OSQP keeps its last iterate and adapted
            # step size, which after a bad state stall it for thousands of iterations.
            self._backend = self._restarted(self._backend)
        x_lin, u_lin = self._linearization_point(state, curvature, trusted)
        previous_input = self._plan.inputs[0] if self._plan is not None else np.zeros(NU)
        z_warm: np.ndarray | None = None
        y_warm: np.ndarray | None = None

        iterations, solve_time, update_time = 0, 0.0, 0.0
        solution: QpSolution | None = None
        st = self.settings
        # A warm cycle has one more round, used only when its plan moved along the road and
        # left the corridor there (_moved_outside).
        rounds = st.sqp_iterations + 1 if trusted else max(st.sqp_iterations,
                                                            st.cold_start_sqp_iterations)
        for round_index in range(rounds):
            qp = self.qp.update(state, x_lin, u_lin, curvature, envelope, speed_ref_mps,
                                lateral_ref_m, previous_input)
            if self._backend is None:
                self._backend = make_backend(self._backend_name, self.settings, qp)
            if round_index == 0 and trusted:
                z_warm, y_warm = self._warm_start()
            if self.qp_capture is not None:
                self.qp_capture(qp, z_warm, y_warm)
            # The speed band moved away from the warm start where the last plan was (knots
            # 1..N-1; knot N is new), slack included: an emergency stop begins or ends, and the
            # active set changes along the horizon, which ADMM takes hundreds of iterations
            # over (MpcSettings.direct_handover_speed_mps); right after a hand-over, while the
            # manoeuvre goes on, already when it moves at all.
            at_once = False
            if z_warm is not None and self._backend.hands_over:
                limit = (st.direct_handover_speed_after_handover_mps
                         if self._backend.after_handover else st.direct_handover_speed_mps)
                at_once = self.qp.speed_rows_violation(z_warm) > limit
            solution = self._solve_checked(self._backend, qp, z_warm, y_warm, at_once)
            if (self._backend.hands_over and solution.detail != "piqp"
                    and solution.status.usable and solution.x is not None
                    and self._dynamics_gap(solution.x) > self.settings.consistency_tolerance_m):
                solution = self._consistent(self._backend, qp, solution)
            # -1 (not reported by the backend) stays -1
            iterations = -1 if solution.iterations < 0 or iterations < 0 else iterations + solution.iterations
            solve_time += solution.solve_time_s
            update_time += solution.update_time_s
            if not solution.status.usable or solution.x is None:
                break
            previous = x_lin
            x_lin = self.qp.unshift_states(solution.x, state[_S])
            u_lin = self.layout.inputs(solution.x).copy()
            z_warm, y_warm = solution.x, solution.y
            if round_index + 1 < rounds:
                if trusted:
                    done = (round_index + 1 >= st.sqp_iterations
                            and not self._moved_outside(previous, x_lin, solution.x, envelope))
                else:
                    done = self._converged(previous, x_lin, st.cold_start_tolerance_m)
                if done:
                    break
        if solution is None or not solution.status.usable or solution.x is None:
            if solution is None:
                solution = QpSolution(None, None, SolverStatus.UNSOLVED, -1, 0.0)
            return self._fallback(state, envelope, curvature, solution, iterations, solve_time,
                                  update_time, start)

        z = solution.x
        slack, speed_slack = np.zeros(self.layout.N + 1), np.zeros(self.layout.N + 1)
        np.maximum(self.layout.lateral_slack(z), 0.0, out=slack[1:])
        np.maximum(self.layout.speed_slack(z), 0.0, out=speed_slack[1:])
        for array in (x_lin, u_lin, slack, speed_slack):
            array.setflags(write=False)  # the plan's own from here: it keeps them, uncopied
        plan = Plan._of_own_arrays(x_lin, u_lin, envelope, slack, speed_slack, solution.status,
                                   iterations, solve_time, time.perf_counter() - start,
                                   self._backend_name, False, solution.detail, update_time)
        self._plan, self._dual, self._fallback_age = plan, solution.y, 0
        return plan

    def stop(self, state: np.ndarray, envelope: Envelope, curvature: Curvature, status: SolverStatus,
             detail: str) -> Plan:
        """A plan that brakes to standstill with the steering held, solving nothing.

        For a state no plan should be made from (:attr:`SolverStatus.OFF_CORRIDOR`,
        :attr:`SolverStatus.OFF_ROAD`): full comfortable braking and a zero steering rate (the
        one command that is safe without knowing where the road is). The plan is a fallback,
        so the next solve starts cold from the state it is given.

        Parameters
        ----------
        state
            The Frenet state ``(s [m], d [m], heading error [rad], speed [m/s], steer [rad])``,
            shape (5,).
        envelope
            The envelope the plan is reported against.
        curvature
            Reference-path curvature: a number or a vectorised ``kappa(s)`` [1/m].
        status
            Why nothing is solved (:attr:`SolverStatus.OFF_CORRIDOR` or
            :attr:`SolverStatus.OFF_ROAD`).
        detail
            The plan's message, saying what was wrong.
        """
        with self._lock:
            return self._stop(np.asarray(state, float), envelope, curvature, status, detail,
                              time.perf_counter())

    def _stop(self, state: np.ndarray, envelope: Envelope, curvature: Curvature, status: SolverStatus,
              detail: str, start: float) -> Plan:
        inputs = self.braking_inputs(state)
        inputs[:, 1] = 0.0
        states = limited_rollout(self.qp.model, state, inputs, self.settings.dt_s, curvature)
        lateral, speed = envelope_violation(states, envelope, self.params)
        plan = Plan(states=states, inputs=inputs, envelope=envelope, slack=lateral, speed_slack=speed,
                    status=status, iterations=0, solve_time_s=0.0,
                    total_time_s=time.perf_counter() - start, backend=self._backend_name, fallback=True,
                    detail=detail, update_time_s=0.0)
        self._plan, self._dual, self._fallback_age = plan, None, 0
        return plan

    @staticmethod
    def _outside_corridor_m(state: np.ndarray, envelope: Envelope) -> float:
        """How far the rear axle lies outside the corridor's lateral bounds at its position [m]."""
        # The lateral rows only: two look-ups of the four (the same bits as envelope.at's).
        lower, upper = envelope.lateral_at(float(state[_S]))
        d = float(state[_D])
        return max(float(lower[0]) - d, d - float(upper[0]), 0.0)

    # Helpers -------------------------------------------------------------------------------
    @staticmethod
    def _restarted(backend: QpBackend | None) -> QpBackend | None:
        """The backend restarted in place, or None (build a new one) when it cannot be."""
        return backend if backend is not None and backend.restart() else None

    @staticmethod
    def _solve_checked(backend: QpBackend, qp: QpData, z_warm: np.ndarray | None,
                       y_warm: np.ndarray | None, at_once: bool = False) -> QpSolution:
        """Reject non-finite QP data before the solver, and turn a solver exception into a status.

        ``at_once`` hands an ``osqp-piqp`` backend's QP to PIQP without OSQP's attempt.

        NaN can come from the caller's curvature function or a state the model cannot handle
        (``1 - kappa d = 0``); the closed loop then gets a fallback plan, not an exception.
        """
        if not qp.is_finite():
            return QpSolution(None, None, SolverStatus.INVALID_QP_DATA, -1, 0.0)
        try:
            if at_once and backend.hands_over:
                return backend.hand_over(qp)
            return backend.solve(qp, z_warm, y_warm)
        except (ValueError, RuntimeError, ArithmeticError) as error:
            return QpSolution(None, None, SolverStatus.SOLVER_ERROR, -1, 0.0,
                              detail=type(error).__name__)

    def _consistent(self, backend: QpBackend, qp: QpData, solution: QpSolution) -> QpSolution:
        """A solution that passes the consistency check: OSQP refined, else PIQP's."""
        limit = self.settings.consistency_refine_iterations
        if limit > 0:
            refined = backend.continue_solve(solution, limit)
            if (refined.status.usable and refined.x is not None
                    and self._dynamics_gap(refined.x) <= self.settings.consistency_tolerance_m):
                return refined
            solution = refined
        return backend.hand_over(qp, solution)

    def _moved_outside(self, linearised: np.ndarray, solved: np.ndarray, z: np.ndarray,
                       envelope: Envelope) -> bool:
        """Whether a plan that moved along the road puts the body outside the corridor there.

        The QP's corridor rows hold the bounds at ``linearised``'s positions; when some knot of
        ``solved`` is more than ``settings.relinearize_tolerance_m`` (and at most
        ``settings.relinearize_max_move_m``) away from them, its body is checked against the
        corridor at its own positions (exact corners, beyond its slack), and more than
        ``settings.consistency_tolerance_m`` outside asks for another round.
        """
        st = self.settings
        moved = float(np.abs(solved[:, _S] - linearised[:, _S]).max())
        if not st.relinearize_tolerance_m < moved <= st.relinearize_max_move_m:
            return False
        outside = envelope_violation(solved[1:], envelope, self.params)[0]
        return bool((outside - np.maximum(self.layout.lateral_slack(z), 0.0)).max()
                    > st.consistency_tolerance_m)

    @staticmethod
    def _converged(linearised: np.ndarray, solved: np.ndarray, tolerance_m: float) -> bool:
        """Whether a solve moved the planned positions (s, d) by less than ``tolerance_m``.

        ``linearised`` and ``solved`` are (N+1, 5) state trajectories.
        """
        return bool(np.abs(solved[:, :2] - linearised[:, :2]).max() < tolerance_m)

    def _dynamics_gap(self, z: np.ndarray) -> float:
        """How far the states implied by ``z``'s inputs put the body outside the corner rows [m].

        An ADMM iterate meets each dynamics row only to its tolerance (about 1e-3); a 1e-3 rad
        steering residual per step compounds into decimetres at the horizon's end, where the
        plan's own states are inside but the car driving its inputs is not (measured: 1 cm
        and, at a tighter eps_rel, 28 cm). The states are re-derived from the inputs through
        the last QP's own (linear) dynamics rows, and the body corners checked against their
        rows with the solution's slack, by one compiled function
        (:meth:`MpcQp.implied_corner_gap`): about 13 us a cycle in the closed loop, where a
        forward substitution over the knots in NumPy took about 180 us and a SciPy sparse
        triangular solve 0.7 ms.
        """
        return self.qp.implied_corner_gap(z)

    def _trusted(self, state: np.ndarray) -> bool:
        """Whether the previous plan may serve as linearisation point and warm start now.

        Not after a fallback (its trajectory is a rollout, not an optimum, and may come from a
        bad state), nor when the measured state is far from what the plan predicted for now,
        nor when the plan's body is far outside its corridor (``settings.untrusted_slack_m``):
        linearised around such a plan, the next QP is as far outside again.
        """
        plan = self._plan
        if plan is None or plan.fallback or float(plan.slack.max()) > self.settings.untrusted_slack_m:
            return False
        # Five floats: 3 against 6 us in NumPy. NaN is never within the radius, as in NumPy.
        return all(abs(predicted - measured) <= radius for predicted, measured, radius
                   in zip(plan.states[1].tolist(), state.tolist(), _TRUST_RADIUS, strict=True))

    def _linearization_point(self, state: np.ndarray, curvature: Curvature, trusted: bool
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The previous plan shifted by one step, or a coasting rollout without a trusted one."""
        n, dt = self.layout.N, self.settings.dt_s
        if self._plan is None or not trusted:
            return self._coasting(state, curvature), np.zeros((n, NU))
        x_lin = np.empty((n + 1, NX))
        x_lin[:n] = self._plan.states[1:]
        x_lin[n] = self._plan.states[n]
        x_lin[n, _S] += dt * max(float(x_lin[n, _V]), 0.0) * math.cos(x_lin[n, _PSI])
        x_lin[0] = state
        u_lin = np.empty((n, NU))
        u_lin[:-1] = self._plan.inputs[1:]
        u_lin[-1] = self._plan.inputs[-1]
        return x_lin, u_lin

    def _coasting(self, state: np.ndarray, curvature: Curvature) -> np.ndarray:
        """The states of coasting from ``state`` (zero inputs), shape (N+1, 5)."""
        if (not callable(curvature) and state[_V] >= 0.0
                and abs(state[_STEER]) <= self.params.max_steer_rad):
            return np.asarray(self._coast(state, curvature))
        return limited_rollout(self.qp.model, state, np.zeros((self.layout.N, NU)),
                               self.settings.dt_s, curvature)

    def _warm_start(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The last plan shifted as primal (after :meth:`MpcQp.update` around it) and its duals."""
        if self._plan is None or not self.settings.warm_start:
            return None, None
        lay = self.layout
        z = self.qp.linearization_primal(self._plan.slack[2:], self._plan.speed_slack[2:])
        y = lay.shift_dual(self._dual) if self._dual is not None else np.zeros(lay.n_constraints)
        return z, y

    def braking_inputs(self, state: np.ndarray) -> np.ndarray:
        """A braking profile within the actuator limits.

        Full comfortable braking to standstill, the steering wheel returned towards straight, shape (N, 2).

        Parameters
        ----------
        state
            The Frenet state ``(s [m], d [m], heading error [rad], speed [m/s], steer [rad])``,
            shape (5,).
        """
        p, dt, n = self.params, self.settings.dt_s, self.layout.N
        inputs = np.zeros((n, NU))
        speed, steer = float(state[_V]), float(state[_STEER])
        for k in range(n):
            accel = -min(p.max_decel_mps2, max(speed, 0.0) / dt)
            rate = float(np.clip(-steer / dt, -p.max_steer_rate_radps, p.max_steer_rate_radps))
            inputs[k] = accel, rate
            speed += accel * dt
            steer += rate * dt
        return inputs

    def _fallback(self, state: np.ndarray, envelope: Envelope, curvature: Curvature,
                  solution: QpSolution, iterations: int, solve_time: float, update_time: float,
                  start: float) -> Plan:
        n = self.layout.N
        self._fallback_age += 1
        if self._plan is not None and self._fallback_age < n:
            inputs = np.empty((n, NU))
            inputs[:-1] = self._plan.inputs[1:]
            inputs[-1] = self.braking_inputs(self._plan.states[-1])[0]
        else:
            inputs = self.braking_inputs(state)
        states = limited_rollout(self.qp.model, state, inputs, self.settings.dt_s, curvature)
        lateral, speed = envelope_violation(states, envelope, self.params)
        plan = Plan(states=states, inputs=inputs, envelope=envelope, slack=lateral,
                    speed_slack=speed, status=solution.status, iterations=iterations,
                    solve_time_s=solve_time, total_time_s=time.perf_counter() - start,
                    backend=self._backend_name, fallback=True, detail=solution.detail,
                    update_time_s=update_time)
        # Kept to continue the fallback if the next solve fails too; the next solve itself starts
        # cold (see _trusted), and the solver's duals no longer fit anything.
        self._plan, self._dual = plan, None
        return plan
