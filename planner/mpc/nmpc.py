"""A full nonlinear MPC of the same problem, solved by IPOPT through CasADi (the usual choice).

It has the QP's cost, the same soft envelope and hard actuator limits, but the nonlinear
(RK4) dynamics, the exact body corners and the vehicle's speed-dependent limits at the plan's
own speeds (the QP bounds them at its linearisation's, :mod:`planner.mpc.limits`); envelope
bounds and references are looked up along the previous plan shifted by one step, exactly as
the QP does. Warm-started with the shifted primal and dual solution. Used as the reference in
the solver-timing benchmark.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from constraints import Envelope
from planner.mpc.controller import checked_envelope, limited_rollout
from planner.mpc.plan import Plan, SolverStatus, envelope_violation
from planner.mpc.qp import NU, NX, MpcQp, shift_blocks
from planner.mpc.settings import MpcSettings
from preempt_base.validation import require_finite_array
from vehicle import VehicleParams

__all__ = ["NonlinearMpc"]

Curvature = float | Callable[[np.ndarray], np.ndarray]

_IPOPT_STATUS = {
    "Maximum_Iterations_Exceeded": SolverStatus.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": SolverStatus.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": SolverStatus.TIME_LIMIT,
    "Infeasible_Problem_Detected": SolverStatus.INFEASIBLE,
    "Solved_To_Acceptable_Level": SolverStatus.SOLVED_INACCURATE,
}


class NonlinearMpc:
    """Nonlinear MPC with IPOPT; same interface as :class:`planner.MpcController`.

    Parameters
    ----------
    params
        Vehicle geometry and limits.
    settings
        Horizon and weights (``backend`` and the QP tolerances are ignored).
    tolerance
        IPOPT's convergence tolerance.
    """

    def __init__(self, params: VehicleParams | None = None, settings: MpcSettings | None = None,
                 tolerance: float = 1e-8) -> None:
        self.params = p = params if params is not None else VehicleParams()
        self.settings = st = settings if settings is not None else MpcSettings()
        self.helper = MpcQp(p, st)  # envelope look-up, references and terminal weight
        n = self.N = st.horizon_steps
        step = self.helper.model.discrete_function(st.dt_s)
        X, U = ca.SX.sym("X", NX, n + 1), ca.SX.sym("U", NU, n)
        EL, EV = ca.SX.sym("EL", n), ca.SX.sym("EV", n)
        # parameters: x0 (s relative), kappa, corridor (lo, hi, vlo, vhi), d_ref, v_ref, s_lin,
        # previous input, terminal weight
        x0, kappa = ca.SX.sym("x0", NX), ca.SX.sym("kappa", n)
        lo, hi, vlo, vhi = (ca.SX.sym(name, n) for name in ("lo", "hi", "vlo", "vhi"))
        d_ref, v_ref, s_lin = ca.SX.sym("d_ref", n), ca.SX.sym("v_ref", n), ca.SX.sym("s_lin", n + 1)
        u_prev, terminal = ca.SX.sym("u_prev", NU), ca.SX.sym("terminal", NX - 1, NX - 1)
        params_sym = ca.vertcat(x0, kappa, lo, hi, vlo, vhi, d_ref, v_ref, s_lin, u_prev,
                                ca.vec(terminal))
        x_next = step.map(n)(X[:, :n], U, kappa.T)
        g = [X[:, 0] - x0, ca.vec(X[:, 1:] - x_next)]
        lon = (p.body_front_m, -p.rear_overhang_m)
        w = p.half_width_m
        d, psi = X[1, 1:].T, X[2, 1:].T
        for length in lon:  # right corners above lo, left corners below hi (with slack)
            g.append(d + length * ca.sin(psi) - w * ca.cos(psi) + EL - lo)
            g.append(d + length * ca.sin(psi) + w * ca.cos(psi) - EL - hi)
        v = X[3, 1:].T
        g += [v + EV - vlo, v - EV - vhi]
        self._n_eq = NX * (n + 1)
        # The speed-dependent limits, exact. The friction circle: v^2 tan(delta) / wheelbase
        # within the lateral acceleration at knots 1..N. The power limit above the switching
        # speed: a_k v_k <= friction * v_switch for the input that starts at knot k (below it
        # the box min(max_accel, friction) is the tighter bound, and braking meets it anyway).
        limit_lo: list[float] = []
        limit_hi: list[float] = []
        if math.isfinite(p.max_lateral_accel_mps2):
            g.append(v * v * ca.tan(X[4, 1:].T) / p.wheelbase_m)
            limit_lo.append(-p.max_lateral_accel_mps2)
            limit_hi.append(p.max_lateral_accel_mps2)
        accel_box = p.max_accel_mps2
        if math.isfinite(p.switching_speed_mps):
            g.append(U[0, :].T * X[3, :n].T)
            limit_lo.append(-ca.inf)
            limit_hi.append(p.friction_accel_mps2 * p.switching_speed_mps)
            accel_box = min(accel_box, p.friction_accel_mps2)
        w_reg = st.weight_position_regularization
        cost = w_reg * ca.sumsqr(X[0, :] - s_lin.T)
        cost += st.weight_lateral * ca.sumsqr(X[1, 1:n] - d_ref[:-1].T)
        cost += st.weight_heading * ca.sumsqr(X[2, 1:n]) + st.weight_steer * ca.sumsqr(X[4, 1:n])
        cost += st.weight_speed * ca.sumsqr(X[3, 1:n] - v_ref[:-1].T)
        err_n = X[1:, n] - ca.vertcat(d_ref[-1], 0.0, v_ref[-1], 0.0)
        cost += ca.bilin(terminal, err_n, err_n)
        cost += st.weight_accel * ca.sumsqr(U[0, :]) + st.weight_steer_rate * ca.sumsqr(U[1, :])
        du = ca.horzcat(U[:, 0] - u_prev, U[:, 1:] - U[:, :-1])
        cost += st.weight_accel_change * ca.sumsqr(du[0, :])
        cost += st.weight_steer_rate_change * ca.sumsqr(du[1, :])
        cost += st.weight_slack_l1 * (ca.sum1(EL) + ca.sum1(EV))
        cost += st.weight_slack_l2 * (ca.sumsqr(EL) + ca.sumsqr(EV))
        z = ca.vertcat(ca.vec(X), ca.vec(U), EL, EV)
        nlp = {"x": z, "p": params_sym, "f": cost, "g": ca.vertcat(*g)}
        options: dict[str, Any] = {
            "ipopt": {"print_level": 0, "tol": tolerance, "warm_start_init_point": "yes",
                      "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
                      "mu_init": 1e-3, "max_iter": 500},
            "print_time": False, "error_on_fail": False}
        self._solver = ca.nlpsol("nmpc", "ipopt", nlp, options)
        inf = np.inf
        decel = p.max_emergency_decel_mps2 if st.use_emergency_braking else p.max_decel_mps2
        lbx_x = np.tile([-inf, -inf, -inf, 0.0, -p.max_steer_rad], (n + 1, 1))
        ubx_x = np.tile([inf, inf, inf, p.max_speed_mps, p.max_steer_rad], (n + 1, 1))
        lbx_x[0], ubx_x[0] = -inf, inf  # x_0 is fixed by its equality constraint
        self._lbx = np.concatenate([lbx_x.ravel(), np.tile([-decel, -p.max_steer_rate_radps], n),
                                    np.zeros(2 * n)])
        self._ubx = np.concatenate([ubx_x.ravel(), np.tile([accel_box, p.max_steer_rate_radps], n),
                                    np.full(2 * n, inf)])
        self._first_accel = NX * (n + 1)  # index of u_0's acceleration in z (the jerk limit's box)
        self._lbg = np.concatenate([np.zeros(self._n_eq), np.tile(np.r_[np.zeros(n), np.full(n, -inf)], 2),
                                    np.zeros(n), np.full(n, -inf), np.repeat(limit_lo, n)])
        self._ubg = np.concatenate([np.zeros(self._n_eq), np.tile(np.r_[np.full(n, inf), np.zeros(n)], 2),
                                    np.full(n, inf), np.zeros(n), np.repeat(limit_hi, n)])
        # (start, knots, width) of the blocks of z and g, for shifting multipliers by one step
        self._z_blocks = ((0, n + 1, NX), (NX * (n + 1), n, NU), (NX * (n + 1) + NU * n, n, 1),
                          (NX * (n + 1) + NU * n + n, n, 1))
        self._g_blocks = ((NX, n, NX), *((self._n_eq + j * n, n, 1) for j in range(6 + len(limit_lo))))
        self.reset()

    def reset(self) -> None:
        """Forget the previous solution."""
        self._plan: Plan | None = None
        self._z: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None

    def _first_input_box(self, speed_mps: float, previous_accel_mps2: float) -> tuple[np.ndarray, np.ndarray]:
        """The variable bounds, with the jerk limit on the first input's acceleration.

        As the QP's (:func:`planner.mpc.limits.speed_dependent_bounds`): within
        ``max_jerk_mps3 * dt`` of the acceleration applied last, under the power limit at the
        current speed, and never an empty box.
        """
        p = self.params
        if not math.isfinite(p.max_jerk_mps3):
            return self._lbx, self._ubx
        step = p.max_jerk_mps3 * self.settings.dt_s
        upper = min(float(self._ubx[self._first_accel]), p.accel_limit_mps2(speed_mps),
                    previous_accel_mps2 + step)
        lower = min(max(float(self._lbx[self._first_accel]), previous_accel_mps2 - step), upper)
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[self._first_accel], ubx[self._first_accel] = lower, upper
        return lbx, ubx

    def solve(self, state: np.ndarray, envelope: Envelope, curvature: Curvature = 0.0,
              speed_ref_mps: float = 10.0, lateral_ref_m: float | np.ndarray | None = None) -> Plan:
        """Plan from ``state``; see :meth:`planner.MpcController.solve`.

        Parameters
        ----------
        state
            The Frenet state ``(s [m], d [m], heading error [rad], speed [m/s], steer [rad])``,
            shape (5,).
        envelope
            Corridor for the body and speed band along ``s``.
        curvature
            Reference-path curvature: a number or a vectorised ``kappa(s)`` [1/m].
        speed_ref_mps
            Desired speed [m/s].
        lateral_ref_m
            Lateral reference for the rear-axle point, scalar or per knot (N+1,) [m]; None as
            :meth:`planner.MpcController.solve`.
        """
        start = time.perf_counter()
        state = require_finite_array("state", state, (NX,)).astype(float, copy=True)
        envelope = checked_envelope(envelope)
        n, dt = self.N, self.settings.dt_s
        if self._plan is None:
            u_lin = np.zeros((n, NU))
            x_lin = limited_rollout(self.helper.model, state, u_lin, dt, curvature)
        else:
            x_lin = np.vstack([self._plan.states[1:], self._plan.states[-1:]])
            x_lin[n, 0] += dt * max(x_lin[n, 3], 0.0)
            u_lin = np.vstack([self._plan.inputs[1:], self._plan.inputs[-1:]])
        x_lin[0] = state
        previous = self._plan.inputs[0] if self._plan is not None else np.zeros(NU)
        helper = self.helper
        helper.update(state, x_lin, u_lin, curvature, envelope, speed_ref_mps, lateral_ref_m, previous)
        s_lin = x_lin[:, 0]
        kappa = (np.broadcast_to(np.asarray(curvature(s_lin[:n]), float), (n,)) if callable(curvature)
                 else np.full(n, float(curvature)))
        kappa_n = float(np.asarray(curvature(s_lin[n:]), float).reshape(-1)[0]) if callable(
            curvature) else float(curvature)
        terminal = helper.terminal_weight(float(helper.speed_ref[-1]), kappa_n)
        x0 = state.copy()
        x0[0] = 0.0
        lo, hi, vlo, vhi = helper.corridor
        par = np.concatenate([x0, kappa, lo, hi, vlo, vhi, helper.lateral_ref, helper.speed_ref,
                              s_lin - state[0], previous, terminal.ravel(order="F")])
        z0 = np.concatenate([(x_lin - np.array([state[0], 0, 0, 0, 0])).ravel(), u_lin.ravel(),
                             np.zeros(2 * n)])
        lbx, ubx = self._first_input_box(float(state[3]), float(previous[0]))
        args = {"x0": z0, "p": par, "lbx": lbx, "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg}
        if self._lam_g is not None and self._lam_x is not None:
            args["lam_g0"], args["lam_x0"] = self._lam_g, self._lam_x
        t_solve = time.perf_counter()
        result = self._solver(**args)
        solve_time = time.perf_counter() - t_solve
        stats = self._solver.stats()
        solved = bool(stats.get("success", False))
        raw = str(stats.get("return_status"))
        status = SolverStatus.SOLVED if solved else _IPOPT_STATUS.get(raw, SolverStatus.FAILED)
        z = np.asarray(result["x"]).ravel()
        states = z[:NX * (n + 1)].reshape(n + 1, NX).copy()
        states[:, 0] += state[0]
        inputs = z[NX * (n + 1):NX * (n + 1) + NU * n].reshape(n, NU).copy()
        slack = np.concatenate([[0.0], z[-2 * n:-n]])
        speed_slack = np.concatenate([[0.0], z[-n:]])
        fallback = not status.usable or not np.isfinite(z).all()
        if fallback:
            states = limited_rollout(self.helper.model, state, inputs, dt, curvature)
            slack, speed_slack = envelope_violation(states, envelope, self.params)
        plan = Plan(states=states, inputs=inputs, envelope=envelope, slack=slack,
                    speed_slack=speed_slack, status=status,
                    iterations=int(stats.get("iter_count", -1)), solve_time_s=solve_time,
                    total_time_s=time.perf_counter() - start, backend="casadi-ipopt-nmpc",
                    fallback=fallback, detail="" if solved else raw)
        self._plan = plan
        # Shift the primal and dual solution for the next warm start.
        lam_g = np.asarray(result["lam_g"]).ravel()
        lam_x = np.asarray(result["lam_x"]).ravel()
        if fallback:
            self._lam_g = self._lam_x = None
        else:
            self._lam_g = shift_blocks(lam_g, self._g_blocks)
            self._lam_x = shift_blocks(lam_x, self._z_blocks)
        return plan

