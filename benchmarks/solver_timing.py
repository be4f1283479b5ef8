"""Solver-timing benchmark: the MPC's backends side by side in a closed loop past a parked hazard.

For each horizon length, every QP backend, the IPOPT nonlinear MPC and the setup-every-cycle
OSQP variant drive the same 200-step closed loop (the plant is the Frenet kinematic bicycle
behind saturating actuators) through an envelope that narrows around a hazard parked on the
right. Per run it records the per-cycle time (linearise + assemble + solve), the solver's own
time, iterations, the closed-loop cost, the largest envelope violation, and how far each plan
is from an exact solve of the same QP.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from constraints import Envelope
from planner.mpc.backends import available_backends, exact_qp_solution
from planner.mpc.controller import MpcController
from planner.mpc.nmpc import NonlinearMpc
from planner.mpc.plan import Plan, envelope_violation
from planner.mpc.qp import QpData, QpLayout, corridor_over_body
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_open, atomic_save
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

__all__ = [
    "DOMPC_VARIANT",
    "NMPC_VARIANT",
    "QP_SET_FORMAT",
    "QP_SET_VERSION",
    "CapturedQp",
    "DoMpcController",
    "HardQpRow",
    "SolverTimingRow",
    "benchmark_curvature",
    "capture_closed_loop_qps",
    "default_variants",
    "format_hard_qp_timing",
    "format_solver_timing",
    "hazard_envelope",
    "read_qp_set",
    "replay_iterations",
    "run_hard_qp_timing",
    "run_solver_timing",
    "select_hard_qps",
    "time_variant",
    "time_variants",
    "write_qp_set",
    "write_solver_timing_csv",
    "write_solver_timing_plot",
]

NMPC_VARIANT = "casadi-ipopt-nmpc"
"""Name of the nonlinear-MPC variant in the benchmark table."""
DOMPC_VARIANT = "do-mpc"
"""Name of the do-mpc variant (the same problem in do-mpc 5 with IPOPT; needs the ``bench``
extra)."""


class DoMpcController:
    """The MPC's problem written for do-mpc (IPOPT), for the benchmark's peer comparison.

    Same discrete RK4 bicycle, stage and input-change weights, terminal LQR weight, actuator
    and state bounds, and the exact body corners against the corridor (looked up along the
    previous plan shifted by one step, as the QP does) as soft constraints with the L1 slack
    weight (do-mpc's soft constraints are linear in their slack, so the L2 term is left out).
    do-mpc warm-starts IPOPT from its previous solution. Same interface as
    :class:`planner.MpcController` (``solve`` returns a :class:`planner.Plan`).
    """

    def __init__(self, params: VehicleParams, settings: MpcSettings) -> None:
        try:
            import casadi as ca
            import do_mpc
        except ImportError as error:  # pragma: no cover - depends on the installation
            raise InvalidInputError('the do-mpc variant needs do-mpc: pip install "preemptive-planner[bench]"'
                                    ) from error
        from planner.mpc.qp import MpcQp

        self.params, self.settings = params, settings
        self.helper = MpcQp(params, settings)
        p, st = params, settings
        n = self.N = st.horizon_steps
        step = self.helper.model.discrete_function(st.dt_s)
        model = do_mpc.model.Model("discrete", "SX")
        x = model.set_variable("_x", "x", shape=(5, 1))
        u = model.set_variable("_u", "u", shape=(2, 1))
        names = ("kappa", "lo", "hi", "vlo", "vhi", "d_ref", "v_ref", "s_ref")
        tvp = {name: model.set_variable("_tvp", name) for name in names}
        model.set_rhs("x", step(x, u, tvp["kappa"]))
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = n
        mpc.settings.t_step = st.dt_s
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                                    "ipopt.max_iter": 500}
        terminal = self.helper.terminal_weight(12.0, 0.0)
        err = x[1:] - ca.vertcat(tvp["d_ref"], 0.0, tvp["v_ref"], 0.0)
        lterm = (st.weight_position_regularization * (x[0] - tvp["s_ref"]) ** 2
                 + st.weight_lateral * (x[1] - tvp["d_ref"]) ** 2 + st.weight_heading * x[2] ** 2
                 + st.weight_speed * (x[3] - tvp["v_ref"]) ** 2 + st.weight_steer * x[4] ** 2
                 + st.weight_accel * u[0] ** 2 + st.weight_steer_rate * u[1] ** 2)
        mpc.set_objective(lterm=lterm, mterm=ca.bilin(ca.DM(terminal), err, err))
        mpc.set_rterm(u=np.array([st.weight_accel_change, st.weight_steer_rate_change]))
        decel = p.max_emergency_decel_mps2 if st.use_emergency_braking else p.max_decel_mps2
        mpc.bounds["lower", "_u", "u"] = np.array([-decel, -p.max_steer_rate_radps])
        mpc.bounds["upper", "_u", "u"] = np.array([p.max_accel_mps2, p.max_steer_rate_radps])
        mpc.bounds["lower", "_x", "x"] = np.array([-np.inf, -np.inf, -np.inf, 0.0, -p.max_steer_rad])
        mpc.bounds["upper", "_x", "x"] = np.array([np.inf, np.inf, np.inf, p.max_speed_mps,
                                                   p.max_steer_rad])
        w = p.half_width_m
        for label, length in (("front", p.body_front_m), ("rear", -p.rear_overhang_m)):
            along = x[1] + length * ca.sin(x[2])
            mpc.set_nl_cons(f"{label}_right", tvp["lo"] - (along - w * ca.cos(x[2])), ub=0.0,
                            soft_constraint=True, penalty_term_cons=st.weight_slack_l1)
            mpc.set_nl_cons(f"{label}_left", along + w * ca.cos(x[2]) - tvp["hi"], ub=0.0,
                            soft_constraint=True, penalty_term_cons=st.weight_slack_l1)
        mpc.set_nl_cons("speed_low", tvp["vlo"] - x[3], ub=0.0, soft_constraint=True,
                        penalty_term_cons=st.weight_slack_l1)
        mpc.set_nl_cons("speed_high", x[3] - tvp["vhi"], ub=0.0, soft_constraint=True,
                        penalty_term_cons=st.weight_slack_l1)
        self._names = names
        self._values = np.zeros((n + 1, len(names)))
        self._template = mpc.get_tvp_template()

        def tvp_fun(t_now: float) -> object:
            for k in range(n + 1):
                for j, name in enumerate(names):
                    self._template["_tvp", k, name] = self._values[k, j]
            return self._template

        mpc.set_tvp_fun(tvp_fun)
        mpc.setup()
        self._mpc = mpc
        self.reset()

    def reset(self) -> None:
        """Forget the previous solution."""
        self._plan: Plan | None = None
        self._started = False

    def solve(self, state: np.ndarray, envelope: Envelope,
              curvature: float | Callable[[np.ndarray], np.ndarray] = 0.0,
              speed_ref_mps: float = 10.0) -> Plan:
        """Plan from ``state`` (see :meth:`planner.MpcController.solve`)."""
        from planner.mpc.controller import checked_envelope, limited_rollout

        start = time.perf_counter()
        state = np.asarray(state, float).copy()
        envelope = checked_envelope(envelope)
        n, dt, helper = self.N, self.settings.dt_s, self.helper
        if self._plan is None:
            u_lin = np.zeros((n, 2))
            x_lin = limited_rollout(helper.model, state, u_lin, dt, curvature)
        else:
            x_lin = np.vstack([self._plan.states[1:], self._plan.states[-1:]])
            x_lin[n, 0] += dt * max(x_lin[n, 3], 0.0)
            u_lin = np.vstack([self._plan.inputs[1:], self._plan.inputs[-1:]])
        x_lin[0] = state
        previous = self._plan.inputs[0] if self._plan is not None else np.zeros(2)
        helper.update(state, x_lin, u_lin, curvature, envelope, speed_ref_mps, None, previous)
        lo, hi, vlo, vhi = helper.corridor
        kappa = (np.broadcast_to(np.asarray(curvature(x_lin[:, 0]), float), (n + 1,))
                 if callable(curvature) else np.full(n + 1, float(curvature)))
        # do-mpc's row k applies to x_k (the constraints of x_0 cannot be met by any input, so
        # row 0 repeats knot 1).
        values = self._values
        values[:, 0] = kappa
        for j, series in enumerate((lo, hi, vlo, vhi, helper.lateral_ref, helper.speed_ref), start=1):
            values[1:, j] = series
            values[0, j] = series[0]
        values[:, 7] = x_lin[:, 0]
        mpc = self._mpc
        if not self._started:
            mpc.x0 = state
            mpc.u0 = previous
            mpc.set_initial_guess()
            self._started = True
        mpc.u0 = previous
        solve_start = time.perf_counter()
        first = np.asarray(mpc.make_step(state), float).ravel()
        solve_time = time.perf_counter() - solve_start
        stats = mpc.solver_stats
        success = bool(stats.get("success", False))
        states = np.array([np.asarray(mpc.opt_x_num["_x", k, 0, -1], float).ravel() for k in range(n + 1)])
        inputs = np.array([np.asarray(mpc.opt_x_num["_u", k, 0], float).ravel() for k in range(n)])
        inputs[0] = first
        from planner.mpc.plan import SolverStatus

        fallback = not success or not np.isfinite(states).all()
        if fallback:
            states = limited_rollout(helper.model, state, inputs, dt, curvature)
        lateral, speed = envelope_violation(states, envelope, self.params)
        plan = Plan(states=states, inputs=inputs, envelope=envelope, slack=lateral,
                    speed_slack=speed, status=SolverStatus.SOLVED if success else SolverStatus.FAILED,
                    iterations=int(stats.get("iter_count", -1)), solve_time_s=solve_time,
                    total_time_s=time.perf_counter() - start, backend=DOMPC_VARIANT,
                    fallback=fallback, detail="" if success else str(stats.get("return_status")))
        self._plan = plan
        return plan


@dataclass(frozen=True)
class SolverTimingRow:
    """One variant at one horizon length."""

    variant: str
    """Backend name, or :data:`NMPC_VARIANT`."""
    horizon_steps: int
    """Horizon N."""
    cycle_median_ms: float
    """Median per-cycle time (linearise + assemble + solve) [ms]."""
    cycle_p95_ms: float
    """95th percentile per-cycle time [ms]."""
    cycle_p99_ms: float
    """99th percentile per-cycle time [ms]."""
    cycle_max_ms: float
    """Largest per-cycle time [ms]."""
    cpu_median_ms: float
    """Median per-cycle CPU time of the process [ms]: unlike wall time, not inflated when other
    programs preempt this one."""
    cpu_p99_ms: float
    """99th percentile per-cycle CPU time [ms]."""
    solver_median_ms: float
    """Median of the solver's own time (handing over the values and solving) [ms]."""
    overhead: float
    """Median cycle time / median solver time: how much of the cycle is not the solver's."""
    iterations_median: float
    """Median solver iterations per cycle (-1 if not reported)."""
    iterations_max: int
    """Most solver iterations in a cycle (-1 if not reported)."""
    closed_loop_cost: float
    """Stage cost summed over the executed closed loop (same weights as the MPC)."""
    max_violation_cm: float
    """Largest closed-loop distance of the body outside the corridor [cm]."""
    max_exact_distance_cm: float
    """Largest lateral distance between a plan and the exact solve of its QP [cm] (NaN for the NMPC)."""
    fallbacks: int
    """Cycles in which the solver failed and a fallback plan was used."""


def benchmark_curvature(s_m: np.ndarray | float) -> np.ndarray:
    """Curvature of the benchmark road: a gentle S-bend, at most 2e-3 1/m (500 m radius) [1/m].

    Parameters
    ----------
    s_m
        Positions along the benchmark road [m].
    """
    return 2e-3 * np.sin(2.0 * np.pi * np.asarray(s_m, float) / 250.0)


def hazard_envelope(
    hazard_s_m: float = 80.0,
    hazard_length_m: float = 9.0,
    hazard_left_edge_m: float = -0.6,
    clearance_m: float = 0.5,
    lane_width_m: float = 3.5,
    cruise_speed_mps: float = 12.0,
    passing_speed_mps: float = 8.0,
    road_length_m: float = 400.0,
) -> Envelope:
    """An envelope that narrows around a hazard parked on the right of the ego lane.

    Away from the hazard the body stays in the ego lane; from 30 m before it the corridor opens
    into the adjacent lane, and beside it the right bound rises to the hazard's left edge plus a
    clearance, with ramps of 15 m before and 5 m after. The speed band caps the speed at
    ``passing_speed_mps`` from 20 m before the hazard to its end.

    Parameters
    ----------
    hazard_s_m
        Centre of the hazard along the road [m].
    hazard_length_m
        Length of the hazard [m].
    hazard_left_edge_m
        Lateral offset of the hazard's left edge [m].
    clearance_m
        Room kept from the hazard's edge beside it [m].
    lane_width_m
        Lane width [m].
    cruise_speed_mps
        Speed cap away from the hazard [m/s].
    passing_speed_mps
        Speed cap beside the hazard [m/s].
    road_length_m
        Length of the envelope [m].
    """
    half = 0.5 * lane_width_m
    start, end = hazard_s_m - 0.5 * hazard_length_m, hazard_s_m + 0.5 * hazard_length_m
    s = np.arange(0.0, road_length_m + 0.25, 0.5)
    right = np.interp(s, [start - 15.0, start, end, end + 5.0],
                      [-half, hazard_left_edge_m + clearance_m, hazard_left_edge_m + clearance_m,
                       -half])
    left = np.where((s > start - 30.0) & (s < end + 20.0), half + lane_width_m, half)
    speed_upper = np.where((s > start - 20.0) & (s < end), passing_speed_mps, cruise_speed_mps + 3.0)
    return Envelope(s_m=s, lateral_lower_m=right, lateral_upper_m=left,
                    speed_lower_mps=np.zeros_like(s), speed_upper_mps=speed_upper,
                    source="solver-timing-hazard")


def _stage_costs(states: np.ndarray, inputs: np.ndarray, envelope: Envelope, params: VehicleParams,
                 settings: MpcSettings, speed_ref_mps: float) -> float:
    """The MPC's stage cost evaluated along an executed trajectory (states (T+1, 5), inputs (T, 2))."""
    st = settings
    x = states[1:]
    lo, hi, vlo, vhi = corridor_over_body(envelope, x[:, 0], params.rear_overhang_m,
                                          params.body_front_m)
    w = params.half_width_m
    both = np.isfinite(lo) & np.isfinite(hi)
    ref = np.where(both, 0.5 * (np.where(both, lo, 0.0) + np.where(both, hi, 0.0)), st.lateral_offset_m)
    d_ref = np.where(lo + w <= hi - w, np.clip(ref, lo + w, hi - w), ref)
    v_ref = np.clip(speed_ref_mps, vlo, vhi)
    du = np.diff(np.vstack([np.zeros(2), inputs]), axis=0)
    lateral, speed = envelope_violation(x, envelope, params)
    cost = (st.weight_lateral * (x[:, 1] - d_ref) ** 2 + st.weight_heading * x[:, 2] ** 2
            + st.weight_speed * (x[:, 3] - v_ref) ** 2 + st.weight_steer * x[:, 4] ** 2
            + st.weight_accel * inputs[:, 0] ** 2 + st.weight_steer_rate * inputs[:, 1] ** 2
            + st.weight_accel_change * du[:, 0] ** 2 + st.weight_steer_rate_change * du[:, 1] ** 2
            + st.weight_slack_l1 * (lateral + speed) + st.weight_slack_l2 * (lateral ** 2 + speed ** 2))
    return float(cost.sum())


class _ClosedLoopRun:
    """One variant's closed loop, advanced one cycle at a time (so variants can run in lockstep)."""

    def __init__(self, variant: str, horizon_steps: int, steps: int, params: VehicleParams,
                 settings: MpcSettings, envelope: Envelope, curvature: Callable[[np.ndarray], np.ndarray],
                 speed_ref_mps: float, initial_speed_mps: float, reference_solver: str | None) -> None:
        self.variant, self.horizon_steps = variant, horizon_steps
        self.nmpc = variant in (NMPC_VARIANT, DOMPC_VARIANT)
        self.params, self.envelope, self.curvature = params, envelope, curvature
        self.speed_ref_mps = speed_ref_mps
        self.reference_solver = None if self.nmpc else reference_solver
        backend = "osqp" if self.nmpc else variant
        self.settings = MpcSettings(**{**asdict(settings), "horizon_steps": horizon_steps,
                                       "backend": backend})
        self.controller: MpcController | NonlinearMpc | DoMpcController
        if variant == NMPC_VARIANT:
            self.controller = NonlinearMpc(params, self.settings)
        elif variant == DOMPC_VARIANT:
            self.controller = DoMpcController(params, self.settings)
        else:
            self.controller = MpcController(params, self.settings)
        self.plant = Plant(KinematicBicycle(params, "frenet"),
                           np.array([0.0, 0.0, 0.0, initial_speed_mps, 0.0]),
                           PlantSettings(dt_s=self.settings.dt_s, substeps=4), curvature)
        self.cycle_s, self.solver_s, self.iterations = np.empty(steps), np.empty(steps), np.empty(steps)
        self.cpu_s = np.empty(steps)
        self.states: list[np.ndarray] = [self.plant.state.copy()]
        self.inputs: list[np.ndarray] = []
        self.fallbacks, self.k = 0, 0
        # (QP, planned lateral offsets) of every cycle to compare with the exact solve, after the
        # timed loop: solved in between, the tight reference solve would evict this variant's
        # data from the caches before each of its own cycles, which the NMPC variants (no
        # reference) are spared.
        self._checks: list[tuple[QpData, np.ndarray]] = []

    def cycle(self) -> None:
        """Plan, time it, keep its QP for the exact check, apply the first input."""
        x = self.plant.state.copy()
        start, cpu_start = time.perf_counter(), time.process_time()
        plan = self.controller.solve(x, self.envelope, self.curvature, self.speed_ref_mps)
        self.cycle_s[self.k] = time.perf_counter() - start
        self.cpu_s[self.k] = time.process_time() - cpu_start
        self.solver_s[self.k] = plan.solve_time_s + plan.update_time_s
        self.iterations[self.k] = plan.iterations
        self.fallbacks += int(plan.fallback)
        if self.reference_solver is not None and not plan.fallback:
            qp = self.controller.qp  # type: ignore[union-attr]
            self._checks.append((_copy_qp(QpData(P=qp.P, q=qp.q, A=qp.A, lower=qp.l, upper=qp.u,
                                                 P_changed=False)), plan.states[:, 1].copy()))
        self.states.append(self.plant.step(plan.first_input))
        self.inputs.append(self.plant.last_applied)
        self.k += 1

    def exact_distance_m(self) -> float:
        """Largest lateral distance [m] between a plan and the exact solve of its QP (0 unchecked)."""
        distance = 0.0
        if self.reference_solver is not None:
            layout = self.controller.qp.layout  # type: ignore[union-attr]
            for qp, lateral in self._checks:
                distance = max(distance, _exact_distance(qp, layout, lateral, self.reference_solver))
        return distance

    def summary(self) -> SolverTimingRow:
        """The run's row of the table (the exact check runs here, after the timed cycles)."""
        states, inputs = np.asarray(self.states), np.asarray(self.inputs)
        distance_m = self.exact_distance_m()
        violation, _ = envelope_violation(states, self.envelope, self.params)
        cycle, ms = self.cycle_s[:self.k], 1e3
        return SolverTimingRow(
            variant=self.variant,
            horizon_steps=self.horizon_steps,
            cycle_median_ms=float(np.median(cycle) * ms),
            cycle_p95_ms=float(np.percentile(cycle, 95) * ms),
            cycle_p99_ms=float(np.percentile(cycle, 99) * ms),
            cycle_max_ms=float(cycle.max() * ms),
            cpu_median_ms=float(np.median(self.cpu_s[:self.k]) * ms),
            cpu_p99_ms=float(np.percentile(self.cpu_s[:self.k], 99) * ms),
            solver_median_ms=float(np.median(self.solver_s[:self.k]) * ms),
            overhead=float(np.median(cycle) / max(float(np.median(self.solver_s[:self.k])), 1e-12)),
            iterations_median=float(np.median(self.iterations[:self.k])),
            iterations_max=int(self.iterations[:self.k].max()),
            closed_loop_cost=_stage_costs(states, inputs, self.envelope, self.params, self.settings,
                                          self.speed_ref_mps),
            max_violation_cm=float(violation.max() * 100.0),
            max_exact_distance_cm=(float(distance_m * 100.0) if self.reference_solver
                                   else float("nan")),
            fallbacks=self.fallbacks,
        )


def time_variants(
    variants: Sequence[str],
    horizon_steps: int,
    steps: int = 200,
    params: VehicleParams | None = None,
    settings: MpcSettings | None = None,
    envelope: Envelope | None = None,
    curvature: Callable[[np.ndarray], np.ndarray] = benchmark_curvature,
    speed_ref_mps: float = 12.0,
    initial_speed_mps: float = 10.0,
    reference_solver: str | None = "piqp",
    settle_s: float = 1.0,
    block_cycles: int = 1,
) -> list[SolverTimingRow]:
    """Run the variants' closed loops interleaved and summarise them.

    Interleaving exposes every variant to the same machine load, so their time ratios stay
    meaningful on a busy machine. With ``block_cycles = 1`` they run in lockstep, one cycle
    each in turn: every cycle then starts with the caches full of the other variants' data (an
    IPOPT or do-mpc cycle touches far more memory than a QP cycle), which penalises the
    lightest variant most. Larger blocks run that many consecutive cycles of a variant before
    the next one's, as a controller runs in a planner, and still alternate often enough to
    share the machine's load. Each variant's closed loop is the same either way.

    Parameters
    ----------
    variants
        QP backend names (see :func:`planner.available_backends`) or :data:`NMPC_VARIANT`.
    horizon_steps
        Horizon N.
    steps
        Closed-loop cycles.
    params, settings
        Vehicle and MPC settings (``settings.backend`` and ``horizon_steps`` are overridden).
    envelope
        Defaults to :func:`hazard_envelope`.
    curvature
        Road curvature ``kappa(s)``, used by the plant and the controller.
    speed_ref_mps, initial_speed_mps
        Desired and initial speed [m/s].
    reference_solver
        qpsolvers solver for the exact QP solve at tight tolerance; None skips that check.
    settle_s
        Pause between building the controllers and the first timed cycle [s].
    block_cycles
        Consecutive cycles of one variant before the next variant's turn (1: lockstep).
    """
    if steps < 1:
        raise InvalidInputError(f"steps must be >= 1, got {steps}")
    if not isinstance(block_cycles, int) or isinstance(block_cycles, bool) or block_cycles < 1:
        raise InvalidInputError(f"block_cycles must be an integer >= 1, got {block_cycles!r}")
    params = params if params is not None else VehicleParams()
    settings = settings if settings is not None else MpcSettings()
    envelope = envelope if envelope is not None else hazard_envelope(cruise_speed_mps=speed_ref_mps)
    runs = [_ClosedLoopRun(name, horizon_steps, steps, params, settings, envelope, curvature,
                           speed_ref_mps, initial_speed_mps, reference_solver) for name in variants]
    # Building the controllers calls LAPACK (the terminal LQR); its worker threads keep spinning
    # for a while afterwards and would be billed to the first cycles. Let them go to sleep.
    time.sleep(settle_s)
    for first in range(0, steps, block_cycles):
        for run in runs:
            for _ in range(min(block_cycles, steps - first)):
                run.cycle()
    return [run.summary() for run in runs]


def time_variant(variant: str, horizon_steps: int, steps: int = 200, **options: object) -> SolverTimingRow:
    """One variant's closed loop alone; ``options`` as for :func:`time_variants`.

    Parameters
    ----------
    variant
        A QP backend name or :data:`NMPC_VARIANT`.
    horizon_steps
        Horizon N.
    steps
        Closed-loop cycles.
    **options
        Further keywords of :func:`time_variants`.
    """
    return time_variants([variant], horizon_steps, steps, **options)[0]  # type: ignore[arg-type]


def _exact_distance(qp: QpData, layout: QpLayout, lateral_m: np.ndarray, solver: str) -> float:
    """Largest distance [m] between planned lateral offsets (N+1,) and the exact solve of ``qp``."""
    exact = exact_qp_solution(qp, solver)
    if exact.x is None:
        return float("nan")
    return float(np.abs(layout.states(exact.x)[:, 1] - lateral_m).max())


def run_solver_timing(
    horizons: Sequence[int] = (25, 50, 100, 200),
    variants: Sequence[str] | None = None,
    steps: int = 200,
    reference_solver: str | None = "piqp",
    progress: Callable[[str], None] | None = None,
    settings: MpcSettings | None = None,
    block_cycles: int = 1,
) -> list[SolverTimingRow]:
    """Every variant at every horizon, interleaved; default: all backends and the NMPC.

    ``settings`` are the MPC settings of every variant (backend and horizon replaced);
    :class:`MpcSettings` () when None; ``preempt bench solver`` passes the planner's
    (``PlannerSettings().mpc``). ``block_cycles`` as for :func:`time_variants` (1: lockstep).

    Parameters
    ----------
    horizons
        Horizons N to time.
    variants
        QP backend names or :data:`NMPC_VARIANT`; :func:`default_variants` when None.
    steps
        Closed-loop cycles per variant and horizon.
    reference_solver
        qpsolvers solver for the exact QP solve at tight tolerance; None skips that check.
    progress
        Receives one line per horizon; None for silence.
    settings
        MPC settings of every variant; :class:`MpcSettings` () when None.
    block_cycles
        Consecutive cycles of one variant before the next variant's turn (1: lockstep).
    """
    names = list(variants) if variants is not None else default_variants()
    rows = []
    for n in horizons:
        if progress is not None:
            progress(f"N={n}: {', '.join(names)}")
        rows += time_variants(names, n, steps=steps, settings=settings, reference_solver=reference_solver,
                              block_cycles=block_cycles)
    return rows


def default_variants() -> list[str]:
    """Every QP backend available here, the IPOPT NMPC, and do-mpc when it is installed."""
    import importlib.util

    names = [*available_backends(), NMPC_VARIANT]
    if importlib.util.find_spec("do_mpc") is not None:
        names.append(DOMPC_VARIANT)
    return names


def format_solver_timing(rows: Sequence[SolverTimingRow]) -> str:
    """A fixed-width table of the rows.

    Parameters
    ----------
    rows
        The rows of :func:`run_solver_timing`.
    """
    header = (f"{'variant':<24} {'N':>4} {'med':>7} {'p95':>7} {'p99':>7} {'max':>7} {'cpu med':>7} "
              f"{'cpu p99':>7} {'solver':>7} {'ovh':>5} "
              f"{'it med':>6} {'it max':>6} {'cost':>10} {'viol cm':>7} {'exact cm':>8} {'fb':>3}")
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(
            f"{r.variant:<24} {r.horizon_steps:>4} {r.cycle_median_ms:>7.3f} {r.cycle_p95_ms:>7.3f} "
            f"{r.cycle_p99_ms:>7.3f} {r.cycle_max_ms:>7.2f} {r.cpu_median_ms:>7.3f} {r.cpu_p99_ms:>7.3f} "
            f"{r.solver_median_ms:>7.3f} {r.overhead:>5.2f} "
            f"{r.iterations_median:>6.0f} {r.iterations_max:>6d} {r.closed_loop_cost:>10.2f} "
            f"{r.max_violation_cm:>7.3f} {r.max_exact_distance_cm:>8.4f} {r.fallbacks:>3d}"
        )
    lines.append("times in ms per cycle (linearise + assemble + solve), wall clock unless 'cpu' "
                 "(process CPU time); solver = the solver's own time (update + solve); "
                 "ovh = cycle / solver")
    return "\n".join(lines)


def write_solver_timing_csv(rows: Sequence[SolverTimingRow], path: str | Path) -> Path:
    """Write the rows as CSV (one column per :class:`SolverTimingRow` field).

    Parameters
    ----------
    rows
        The rows of :func:`run_solver_timing`.
    path
        The CSV file to write.
    """
    path = Path(path)
    with atomic_open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=[f.name for f in fields(SolverTimingRow)])
        writer.writeheader()
        for row in rows:
            writer.writerow(asdict(row))
    return path


def write_solver_timing_plot(rows: Sequence[SolverTimingRow], path: str | Path, steps: int | None = None
                             ) -> Path:
    """PNG of median (line) and p99 (dashed) per-cycle time against N, log scale, per variant.

    ``steps`` (the closed loop's cycles) goes into the title.

    Parameters
    ----------
    rows
        The rows of :func:`run_solver_timing`.
    path
        The PNG file to write.
    steps
        The closed loop's cycles, named in the title; left out when None.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise InvalidInputError(
            'the plot needs matplotlib: pip install "preemptive-planner[plot]"'
        ) from error
    path = Path(path)
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    for variant in dict.fromkeys(r.variant for r in rows):
        mine = sorted((r for r in rows if r.variant == variant), key=lambda r: r.horizon_steps)
        n = [r.horizon_steps for r in mine]
        (line,) = ax.plot(n, [r.cycle_median_ms for r in mine], marker="o", label=variant)
        ax.plot(n, [r.cycle_p99_ms for r in mine], linestyle="--", color=line.get_color())
    ax.set_xscale("log")
    ax.set_yscale("log")
    horizons = sorted({r.horizon_steps for r in rows})
    ax.set_xticks(horizons, [str(n) for n in horizons])
    ax.minorticks_off()
    ax.set_xlabel("horizon N [steps of 0.1 s]")
    ax.set_ylabel("time per cycle [ms] (solid: median, dashed: p99)")
    loop = f"{steps}-step closed loop" if steps is not None else "closed loop"
    ax.set_title(f"MPC cycle time: {loop} past a parked hazard")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", ncols=2)
    fig.tight_layout()
    try:
        atomic_save(path, lambda tmp: fig.savefig(tmp, dpi=120))
    finally:
        plt.close(fig)
    return path


# Captured closed-loop QPs ----------------------------------------------------------------------

QP_SET_FORMAT = "preempt-qp-set"
"""``format`` entry of a QP-set file (:func:`write_qp_set`)."""
QP_SET_VERSION = 1
"""Version of the QP-set file layout."""


@dataclass(frozen=True)
class CapturedQp:
    """One QP of a closed loop as the controller handed it to its solver, with its warm start."""

    qp: QpData
    """The QP (its own copies of the matrices and vectors)."""
    warm_x: np.ndarray | None
    """Primal warm start the controller gave (None: cold start)."""
    warm_y: np.ndarray | None
    """Dual warm start the controller gave (None: cold start)."""
    label: str
    """Where it came from (``scenario/seed/cycle``)."""


def _copy_qp(qp: QpData) -> QpData:
    return QpData(P=qp.P.copy(), q=qp.q.copy(), A=qp.A.copy(), lower=qp.lower.copy(),
                  upper=qp.upper.copy(), P_changed=True)


def capture_closed_loop_qps(families: Sequence[str] | None = None, seeds: Sequence[int] = (0, 1, 2),
                            policy: str = "learned") -> list[CapturedQp]:
    """Every QP a planner policy solves in closed loop over ``families`` x ``seeds``.

    Parameters
    ----------
    families
        Scenario names; the 8 study scenarios when None.
    seeds
        Episode seeds per scenario.
    policy
        A registered planner policy (``learned``, ``rule``, ``lane-keeping``).
    """
    # Imported here: the closed-loop machinery is only needed for capturing.
    from benchmarks.closed_loop import run_episode
    from benchmarks.policies import PlannerPolicy, make_policy
    from scenarios import STUDY_SCENARIO_NAMES, family_scenario

    names = list(STUDY_SCENARIO_NAMES if families is None else families)
    runner = make_policy(policy)
    if not isinstance(runner, PlannerPolicy):
        raise InvalidInputError(f"policy {policy!r} has no planner whose QPs could be captured")
    captured: list[CapturedQp] = []
    where = {"label": ""}

    def capture(qp: QpData, warm_x: np.ndarray | None, warm_y: np.ndarray | None) -> None:
        captured.append(CapturedQp(_copy_qp(qp), None if warm_x is None else warm_x.copy(),
                                   None if warm_y is None else warm_y.copy(),
                                   f"{where['label']}/{len(captured)}"))

    for family in names:
        spec = family_scenario(family)
        for seed in seeds:
            runner.reset(spec, seed)
            if runner.planner is None:  # pragma: no cover - reset always builds it
                raise InvalidInputError("the policy built no planner")
            runner.planner.controller.qp_capture = capture
            where["label"] = f"{family}/{seed}"
            try:
                run_episode(spec, runner, seed)
            finally:
                runner.planner.controller.qp_capture = None
    return captured


def replay_iterations(qps: Sequence[CapturedQp], settings: MpcSettings, backend: str = "osqp"
                      ) -> np.ndarray:
    """Iterations each captured QP takes with ``backend`` from its own warm start, shape (K,).

    One backend is built for the pattern and updated in place, as in the closed loop; -1 where
    the backend does not report iterations, and ``settings.max_iter + 1`` for a failed solve.
    """
    from planner.mpc.backends import make_backend

    if not qps:
        return np.zeros(0, int)
    solver = make_backend(backend, settings, qps[0].qp)
    out = np.empty(len(qps), int)
    for i, item in enumerate(qps):
        solution = solver.solve(item.qp, item.warm_x, item.warm_y)
        out[i] = solution.iterations if solution.status.usable else settings.max_iter + 1
    return out


def select_hard_qps(qps: Sequence[CapturedQp], count: int, settings: MpcSettings) -> list[CapturedQp]:
    """The ``count`` QPs that take the most OSQP iterations with ``settings`` (hardest first)."""
    if count < 1:
        raise InvalidInputError(f"count must be >= 1, got {count}")
    iterations = replay_iterations(qps, settings)
    order = np.argsort(-iterations, kind="stable")[:count]
    return [qps[i] for i in order]


def write_qp_set(qps: Sequence[CapturedQp], path: str | Path) -> Path:
    """Write QPs of one sparsity pattern to a compressed ``.npz`` file (atomically).

    The file holds the two patterns once and the values of every QP stacked; a missing warm
    start is stored as a row of NaN.
    """
    if not qps:
        raise InvalidInputError("no QPs to write")
    first = qps[0].qp
    for item in qps:
        if (item.qp.P.shape != first.P.shape or item.qp.A.shape != first.A.shape
                or item.qp.P.nnz != first.P.nnz or item.qp.A.nnz != first.A.nnz):
            raise InvalidInputError(f"QP {item.label!r} has another sparsity pattern than the first")
    n, m = first.P.shape[0], first.A.shape[0]

    def warm(values: list[np.ndarray | None], size: int) -> np.ndarray:
        return np.vstack([np.full(size, np.nan) if v is None else v for v in values])

    arrays = {
        "format": np.array(QP_SET_FORMAT), "version": np.array(QP_SET_VERSION),
        "P_indptr": first.P.indptr, "P_indices": first.P.indices, "P_shape": np.array(first.P.shape),
        "A_indptr": first.A.indptr, "A_indices": first.A.indices, "A_shape": np.array(first.A.shape),
        "P_data": np.vstack([q.qp.P.data for q in qps]), "q": np.vstack([q.qp.q for q in qps]),
        "A_data": np.vstack([q.qp.A.data for q in qps]),
        "lower": np.vstack([q.qp.lower for q in qps]), "upper": np.vstack([q.qp.upper for q in qps]),
        "warm_x": warm([q.warm_x for q in qps], n), "warm_y": warm([q.warm_y for q in qps], m),
        "labels": np.array([q.label for q in qps]),
    }
    return atomic_save(path, lambda tmp: np.savez_compressed(tmp, **arrays))


def read_qp_set(path: str | Path) -> list[CapturedQp]:
    """The QPs of a file written by :func:`write_qp_set`."""
    import scipy.sparse as sp

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["format"]) != QP_SET_FORMAT or int(data["version"]) != QP_SET_VERSION:
                raise InvalidInputError(f"{path}: not a QP-set file of version {QP_SET_VERSION}")
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, KeyError) as error:
        raise InvalidInputError(f"{path}: cannot read the QP set ({error})") from error
    p_shape, a_shape = tuple(int(v) for v in arrays["P_shape"]), tuple(int(v) for v in arrays["A_shape"])
    out = []
    for i, label in enumerate(arrays["labels"]):
        p = sp.csc_matrix((arrays["P_data"][i], arrays["P_indices"], arrays["P_indptr"]), shape=p_shape)
        a = sp.csc_matrix((arrays["A_data"][i], arrays["A_indices"], arrays["A_indptr"]), shape=a_shape)
        qp = QpData(P=p, q=arrays["q"][i].copy(), A=a, lower=arrays["lower"][i].copy(),
                    upper=arrays["upper"][i].copy(), P_changed=True)
        warm_x, warm_y = arrays["warm_x"][i], arrays["warm_y"][i]
        out.append(CapturedQp(qp, None if np.isnan(warm_x).all() else warm_x.copy(),
                              None if np.isnan(warm_y).all() else warm_y.copy(), str(label)))
    return out


@dataclass(frozen=True)
class HardQpRow:
    """One backend on the captured hard QPs."""

    variant: str
    """Backend name."""
    qps: int
    """QPs solved (each ``repeats`` times)."""
    time_median_ms: float
    """Median solver time per QP (update + solve) [ms]."""
    time_p99_ms: float
    """99th percentile [ms]."""
    time_max_ms: float
    """Largest [ms]."""
    iterations_median: float
    """Median iterations."""
    iterations_max: int
    """Most iterations."""
    failures: int
    """Solves that ended without a usable solution (the controller's fallback)."""
    max_exact_distance_cm: float
    """Largest lateral distance of a solution from the exact solve [cm]."""


def run_hard_qp_timing(qps: Sequence[CapturedQp], variants: Sequence[str] = ("osqp", "osqp-piqp", "piqp"),
                       settings: MpcSettings | None = None, repeats: int = 5,
                       reference_solver: str | None = "clarabel") -> list[HardQpRow]:
    """Every backend on every captured QP from its warm start, interleaved QP by QP.

    Parameters
    ----------
    qps
        Captured QPs of one pattern (:func:`read_qp_set`, :func:`capture_closed_loop_qps`).
    variants
        Backend names.
    settings
        MPC settings (``backend`` is overridden); the planner's defaults when None.
    repeats
        Solves per QP and backend (a fresh backend each round, so no QP warm-starts the next).
    reference_solver
        qpsolvers solver for the exact solve; None skips the distance.
    """
    from dataclasses import replace

    from planner.mpc.backends import make_backend

    if not qps:
        raise InvalidInputError("no QPs to time")
    if repeats < 1:
        raise InvalidInputError(f"repeats must be >= 1, got {repeats}")
    if settings is None:
        from planner import PlannerSettings

        settings = PlannerSettings().mpc
    exact = ([exact_qp_solution(q.qp, reference_solver).x for q in qps] if reference_solver
             else [None] * len(qps))
    layout = QpLayout(settings.horizon_steps)
    times: dict[str, list[float]] = {v: [] for v in variants}
    iterations: dict[str, list[int]] = {v: [] for v in variants}
    failures = dict.fromkeys(variants, 0)
    distance = dict.fromkeys(variants, 0.0)
    for _ in range(repeats):
        for index, item in enumerate(qps):
            for variant in variants:
                backend = make_backend(variant, replace(settings, backend=variant), item.qp)
                solution = backend.solve(item.qp, item.warm_x, item.warm_y)
                times[variant].append(solution.solve_time_s + solution.update_time_s)
                iterations[variant].append(solution.iterations)
                if not solution.status.usable or solution.x is None:
                    failures[variant] += 1
                elif (reference := exact[index]) is not None:
                    gap = np.abs(layout.states(solution.x)[:, 1] - layout.states(reference)[:, 1])
                    distance[variant] = max(distance[variant], float(gap.max()))
    rows = []
    for variant in variants:
        t = np.asarray(times[variant]) * 1e3
        it = np.asarray(iterations[variant])
        rows.append(HardQpRow(variant, len(qps), float(np.median(t)), float(np.percentile(t, 99)),
                              float(t.max()), float(np.median(it)), int(it.max()), failures[variant],
                              100.0 * distance[variant] if reference_solver else float("nan")))
    return rows


def format_hard_qp_timing(rows: Sequence[HardQpRow], bound: int | None = None) -> str:
    """A fixed-width table of :func:`run_hard_qp_timing`."""
    header = (f"{'variant':<16} {'QPs':>4} {'med ms':>7} {'p99 ms':>7} {'max ms':>7} {'it med':>6} "
              f"{'it max':>6} {'fail':>4} {'exact cm':>8}")
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(f"{r.variant:<16} {r.qps:>4} {r.time_median_ms:>7.3f} {r.time_p99_ms:>7.3f} "
                     f"{r.time_max_ms:>7.2f} {r.iterations_median:>6.0f} {r.iterations_max:>6d} "
                     f"{r.failures:>4d} {r.max_exact_distance_cm:>8.4f}")
    note = "captured hard QPs of the learned policy's closed loop, each from its own warm start"
    if bound is not None:
        note += f"; OSQP iteration cap {bound} (fail = the controller's fallback)"
    lines.append(note)
    return "\n".join(lines)
