"""Closed-loop behaviour of the MPC: lane keeping, hazard envelopes, rollout agreement, failures."""

from __future__ import annotations

from dataclasses import replace
from typing import TypedDict, Unpack

import numpy as np
import pytest
import shapely
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from benchmarks.solver_timing import benchmark_curvature, hazard_envelope
from constraints import Envelope, EnvelopeFlag
from planner import MpcController, MpcSettings
from planner.mpc import (
    OsqpPiqpBackend,
    Plan,
    SolverStatus,
    coasting_function,
    envelope_violation,
    limited_rollout,
)
from preempt_base import InvalidInputError
from scenarios import ego_footprint
from tests.conftest import require_extra
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

PARAMS = VehicleParams()


def closed_loop(controller: MpcController, envelope: Envelope, steps: int, x0: np.ndarray,
                speed_ref: float, curvature=0.0):
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), x0, PlantSettings(dt_s=0.1), curvature)
    states, plans = [plant.state.copy()], []
    for _ in range(steps):
        plan = controller.solve(plant.state.copy(), envelope, curvature, speed_ref)
        plans.append(plan)
        states.append(plant.step(plan.first_input))
    return np.asarray(states), plans


def test_straight_road_without_envelope_keeps_the_lane_at_the_reference_speed() -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=30))
    states, plans = closed_loop(mpc, Envelope.unbounded(-10.0, 500.0), 80,
                                np.array([0.0, 0.4, 0.0, 7.0, 0.0]), speed_ref=10.0)
    assert all(p.status == "solved" and not p.fallback for p in plans)
    assert abs(states[-1, 1]) < 0.01          # back on the lane centre (d = 0) within 1 cm
    assert abs(states[-1, 2]) < 1e-3          # aligned with the lane
    assert states[-1, 3] == pytest.approx(10.0, abs=0.05)
    assert np.abs(states[:, 1]).max() <= 0.4 + 1e-6  # no overshoot beyond the start offset


def test_offset_reference_is_tracked() -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=30, lateral_reference="offset",
                                            lateral_offset_m=0.5))
    states, _ = closed_loop(mpc, Envelope.unbounded(-10.0, 500.0), 60,
                            np.array([0.0, 0.0, 0.0, 10.0, 0.0]), speed_ref=10.0)
    assert states[-1, 1] == pytest.approx(0.5, abs=0.01)


def body_outside_corridor_m(states: np.ndarray, envelope: Envelope, params: VehicleParams
                            ) -> np.ndarray:
    """How far the car's rectangle reaches outside the envelope's corridor, per state [m].

    Independent of the planner's corner rows: shapely intersects the body
    (:func:`scenarios.ego_footprint`; on a straight road ``(s, d, heading error)`` is a plane
    pose) with the corridor polygon between the bounds (constant beyond the end knots, like the
    envelope), and measures the farthest point of the part outside (its boundary sampled every
    2 mm). Finite bounds only.
    """
    s = np.concatenate([[envelope.s_m[0] - 1e3], envelope.s_m, [envelope.s_m[-1] + 1e3]])
    lo, hi = (np.concatenate([[b[0]], b, [b[-1]]])
              for b in (envelope.lateral_lower_m, envelope.lateral_upper_m))
    corridor = shapely.Polygon(np.column_stack([np.concatenate([s, s[::-1]]),
                                                np.concatenate([hi, lo[::-1]])]))
    outside = np.zeros(len(states))
    for i, pose in enumerate(states[:, :3]):
        part = ego_footprint(pose, params).difference(corridor)
        if not part.is_empty:
            points = shapely.points(shapely.get_coordinates(shapely.segmentize(part, 0.002)))
            outside[i] = float(shapely.distance(corridor, points).max())
    return outside


def test_the_shapely_footprint_check_sees_a_body_across_a_bound() -> None:
    """The reference itself: 0 inside, the overhang when the body crosses a bound."""
    envelope = Envelope(np.array([0.0, 100.0]), np.array([-1.75, -1.75]), np.array([1.75, 1.75]),
                        np.array([0.0, 0.0]), np.array([20.0, 20.0]))
    inside = np.array([[50.0, 0.0, 0.0, 10.0, 0.0]])
    across = np.array([[50.0, 1.0, 0.0, 10.0, 0.0]])
    turned = np.array([[50.0, 0.0, 0.3, 10.0, 0.0]])
    assert body_outside_corridor_m(inside, envelope, PARAMS)[0] == 0.0
    assert body_outside_corridor_m(across, envelope, PARAMS)[0] == pytest.approx(
        1.0 + PARAMS.half_width_m - 1.75, abs=1e-9)
    # The front-left corner of a body turned by 0.3 rad about the rear axle.
    corner = PARAMS.body_front_m * np.sin(0.3) + PARAMS.half_width_m * np.cos(0.3)
    assert body_outside_corridor_m(turned, envelope, PARAMS)[0] == pytest.approx(corner - 1.75,
                                                                                 abs=1e-9)


@settings(max_examples=8, deadline=None)
@given(
    hazard_s=st.floats(40.0, 60.0),
    hazard_length=st.floats(3.0, 10.0),
    hazard_left_edge=st.floats(-1.5, 0.3),
    speed_cap=st.floats(6.0, 11.0),
)
# The corridor opens into the next lane 6.5 m ahead of the start: the planner's corner rows hold
# the whole body to the narrow bound until its rear has passed the step, and there the L1
# penalty trades 2.3 cm of that margin, while the corner that crosses it is 4.8 m past the step.
@example(hazard_s=41.5, hazard_length=10.0, hazard_left_edge=0.0, speed_cap=6.25)
def test_footprint_stays_inside_random_feasible_hazard_envelopes(
        hazard_s: float, hazard_length: float, hazard_left_edge: float, speed_cap: float) -> None:
    """The plant's body stays inside the corridor (1 cm) and the speed inside the band (0.1 m/s).

    The body is judged by shapely against the corridor's polygon, not by the planner's own
    rule (every corner against the tightest bound over the road the body covers, which is
    stricter than the geometry where the corridor steps; see ``MpcSettings.weight_slack_l1``).

    The speed band is looked up at the predicted positions. Its drop to the passing speed
    happens within one 0.5 m knot spacing (up to 14 m/s per metre), so a position 1 cm off the
    prediction already means 0.1 m/s of band: the speed is checked against the band where the
    body is, or 2 cm behind.
    """
    envelope = hazard_envelope(hazard_s_m=hazard_s, hazard_length_m=hazard_length,
                               hazard_left_edge_m=hazard_left_edge, cruise_speed_mps=10.0,
                               passing_speed_mps=speed_cap, road_length_m=200.0)
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=40))
    states, plans = closed_loop(mpc, envelope, 140, np.array([0.0, 0.0, 0.0, 9.0, 0.0]), 10.0)
    _lateral, speed = envelope_violation(states, envelope, PARAMS)
    behind = states.copy()
    behind[:, 0] -= 0.02
    speed = np.minimum(speed, envelope_violation(behind, envelope, PARAMS)[1])
    assert body_outside_corridor_m(states, envelope, PARAMS).max() <= 0.01
    assert speed.max() <= 0.1
    assert all(p.status == "solved" for p in plans)
    assert states[:, 0].max() > hazard_s + hazard_length  # it did pass the hazard


def test_predicted_states_match_a_nonlinear_rollout_of_the_planned_inputs() -> None:
    """Tolerance: 1 cm / 0.01 rad over the first second, 10 cm over the whole 4 s horizon.

    The QP's prediction is linearised around the previous plan shifted by one step (one
    real-time iteration), so it drifts from the exact rollout towards the horizon's end; the
    first five cycles (linearised around a coasting guess) count for the first second only.
    """
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=40))
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([0.0, 0.0, 0.0, 10.0, 0.0]),
                  PlantSettings(dt_s=0.1), benchmark_curvature)
    envelope = hazard_envelope()
    near, whole = np.zeros(5), np.zeros(5)
    for cycle in range(120):
        plan = mpc.solve(plant.state.copy(), envelope, benchmark_curvature, 12.0)
        rollout = limited_rollout(mpc.qp.model, plan.states[0], plan.inputs, 0.1, benchmark_curvature)
        error = np.abs(rollout - plan.states)
        near = np.maximum(near, error[:11].max(axis=0))
        if cycle >= 5:
            whole = np.maximum(whole, error.max(axis=0))
        plant.step(plan.first_input)
    assert near[:2].max() < 0.01 and near[2] < 0.01
    assert whole[:2].max() < 0.10


def test_more_sqp_iterations_agree_with_one_on_a_gentle_manoeuvre() -> None:
    rti = MpcController(PARAMS, MpcSettings(horizon_steps=30))
    sqp = MpcController(PARAMS, MpcSettings(horizon_steps=30, sqp_iterations=3))
    envelope = hazard_envelope()
    a, _ = closed_loop(rti, envelope, 60, np.array([0.0, 0.0, 0.0, 10.0, 0.0]), 12.0)
    b, plans = closed_loop(sqp, envelope, 60, np.array([0.0, 0.0, 0.0, 10.0, 0.0]), 12.0)
    assert all(p.iterations > 0 for p in plans)
    assert np.abs(a[:, 1] - b[:, 1]).max() < 0.05


def test_unreachable_envelope_gives_the_least_violation_not_an_exception() -> None:
    """A corridor 1 m wide for a 1.85 m car: the best is to overhang 0.425 m on each side."""
    s = np.array([0.0, 300.0])
    envelope = Envelope(s, np.array([-0.5, -0.5]), np.array([0.5, 0.5]), np.array([0.0, 0.0]),
                        np.array([np.inf, np.inf]))
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=20))
    plan = None
    for _ in range(5):
        plan = mpc.solve(np.array([0.0, 0.0, 0.0, 10.0, 0.0]), envelope, 0.0, 10.0)
    assert plan is not None and plan.status == "solved" and not plan.fallback
    expected = 0.5 * (PARAMS.width_m - 1.0)
    np.testing.assert_allclose(plan.slack[1:], expected, atol=2e-3)
    np.testing.assert_allclose(plan.states[:, 1], 0.0, atol=2e-3)


def test_crossed_envelope_is_repaired_and_flagged() -> None:
    s = np.array([0.0, 40.0, 60.0, 300.0])
    envelope = Envelope(s, np.array([-1.75, 2.0, 2.0, -1.75]), np.array([1.75, 1.0, 1.0, 1.75]),
                        np.array([0.0, 9.0, 9.0, 0.0]), np.array([20.0, 5.0, 5.0, 20.0]))
    assert not envelope.is_valid()
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=30))
    plan = mpc.solve(np.array([20.0, 0.0, 0.0, 10.0, 0.0]), envelope, 0.0, 10.0)
    assert EnvelopeFlag.REPAIRED in plan.envelope.flags and plan.envelope.is_valid()
    assert plan.status in ("solved", "solved-inaccurate") and not plan.fallback
    assert plan.slack.max() > 0.0


def test_solver_failure_falls_back_and_never_raises() -> None:
    """An iteration limit of 1 cannot be met: braking profile first, then the shifted plan."""
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=20, max_iter=1, polishing=False))
    state = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
    first = mpc.solve(state, hazard_envelope(), 0.0, 12.0)
    assert first.fallback and first.status == "max-iterations"
    assert np.all(first.inputs[:, 0] <= 0.0) and np.all(first.inputs[:, 0] >= -PARAMS.max_decel_mps2)
    assert first.states[-1, 3] < state[3]
    second = mpc.solve(first.states[1], hazard_envelope(), 0.0, 12.0)
    assert second.fallback
    np.testing.assert_allclose(second.inputs[:-1], first.inputs[1:])


def test_warm_start_is_reused_after_reset() -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=20))
    state = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
    a = mpc.solve(state, Envelope.unbounded(-10, 300), 0.0, 10.0)
    mpc.reset()
    b = mpc.solve(state, Envelope.unbounded(-10, 300), 0.0, 10.0)
    np.testing.assert_allclose(a.states, b.states, atol=1e-6)


def test_plan_is_read_only_and_exposes_the_first_input() -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=10))
    plan = mpc.solve(np.array([0.0, 0.0, 0.0, 5.0, 0.0]), Envelope.unbounded(-10, 300), 0.0, 8.0)
    assert plan.states.shape == (11, 5) and plan.inputs.shape == (10, 2) and plan.slack.shape == (11,)
    assert plan.first_input.shape == (2,) and plan.first_input[0] > 0.0
    assert plan.total_time_s >= plan.solve_time_s > 0.0
    with pytest.raises(ValueError, match="read-only"):
        plan.states[0, 0] = 1.0


def test_a_plan_copies_the_arrays_it_is_given_unless_they_are_its_own_already() -> None:
    """Writable arrays or views are copied (their owner may change them later); a read-only
    float array that owns its memory, which is what the controller hands over, is kept."""
    n = 4
    states, inputs = np.zeros((n + 1, 5)), np.zeros((n, 2))
    owned = np.zeros(n + 1)
    owned.setflags(write=False)
    view = np.zeros(2 * (n + 1))[::2]
    view.setflags(write=False)
    plan = Plan(states=states, inputs=inputs, envelope=Envelope.unbounded(0.0, 10.0), slack=owned,
                speed_slack=view, iterations=1, solve_time_s=0.0, total_time_s=0.0, backend="osqp",
                fallback=False, status="solved")  # type: ignore[arg-type]  # Plan converts the str
    assert plan.slack is owned and plan.status is SolverStatus.SOLVED
    assert plan.states is not states and plan.speed_slack is not view
    states[0, 0] = 1.0
    assert plan.states[0, 0] == 0.0 and not plan.states.flags.writeable


def test_the_warm_start_is_the_last_plan_shifted() -> None:
    """States (along-road position relative to the measured one), inputs and slacks of the last
    plan moved one step, built independently here from the plan."""
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=12))
    state = np.array([0.0, 0.2, 0.0, 8.0, 0.0])
    lane = Envelope.constant(-10.0, 300.0, -1.0, 1.0, 0.0, 7.0)
    first = mpc.solve(state, lane, 0.0, 9.0)
    seen: list[np.ndarray] = []
    mpc.qp_capture = lambda qp, z, y: seen.append(np.array(z))
    now = first.states[1].copy()
    mpc.solve(now, lane, 0.0, 9.0)
    lay, n = mpc.layout, 12
    expected = np.zeros(lay.n_variables)
    x = np.vstack([first.states[1:], first.states[-1:]])
    x[-1, 0] += 0.1 * max(x[-1, 3], 0.0) * np.cos(x[-1, 2])
    x[0] = now
    x[:, 0] -= now[0]
    expected[:lay.u0] = x.ravel()
    expected[lay.u0:lay.el0] = np.vstack([first.inputs[1:], first.inputs[-1:]]).ravel()
    expected[lay.el0:lay.el0 + n - 1] = first.slack[2:]
    expected[lay.ev0:lay.ev0 + n - 1] = first.speed_slack[2:]
    np.testing.assert_allclose(seen[0], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"state": np.array([0.0, np.nan, 0.0, 5.0, 0.0])}, "state must be finite"),
    ({"state": np.zeros(4)}, "state must have shape"),
    ({"speed_ref_mps": -1.0}, "speed_ref_mps"),
    ({"lateral_ref_m": np.zeros(3)}, "lateral_ref_m"),
    ({"envelope": "corridor"}, "envelope must be"),
])
def test_bad_input_is_rejected_with_a_clear_message(kwargs: dict, match: str) -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=10))
    args = {"state": np.array([0.0, 0.0, 0.0, 5.0, 0.0]), "envelope": Envelope.unbounded(0, 100),
            "curvature": 0.0, "speed_ref_mps": 5.0, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        mpc.solve(**args)


def test_unknown_backend_is_rejected() -> None:
    with pytest.raises(InvalidInputError, match="unknown QP backend"):
        MpcController(PARAMS, MpcSettings(backend="gurobi"))


def test_nan_curvature_gives_a_fallback_not_an_exception() -> None:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=10))
    state = np.array([0.0, 0.0, 0.0, 8.0, 0.0])
    good = mpc.solve(state, Envelope.unbounded(-10, 300), 0.0, 8.0)
    bad = mpc.solve(good.states[1], Envelope.unbounded(-10, 300), lambda s: np.full_like(s, np.nan), 8.0)
    assert bad.fallback and bad.status == "invalid-qp-data"
    np.testing.assert_allclose(bad.inputs[:-1], good.inputs[1:])


def _random_envelope(hazard_s: float, hazard_length: float, right_bound: float, left_bound: float,
                     speed_cap: float) -> Envelope:
    """A feasible corridor: the road [-1.75, left_bound], narrowed on the right beside a hazard."""
    start, end = hazard_s - 0.5 * hazard_length, hazard_s + 0.5 * hazard_length
    s = np.arange(-20.0, 260.0, 0.5)
    right = np.interp(s, [start - 15.0, start, end, end + 5.0], [-1.75, right_bound, right_bound, -1.75])
    speed_upper = np.where((s > start - 20.0) & (s < end), speed_cap, 13.0)
    return Envelope(s, right, np.full_like(s, left_bound), np.zeros_like(s), speed_upper)


def _best_road_violation(x0: np.ndarray, left_bound: float, braking: bool, steps: int = 20) -> float:
    """Smallest worst body violation of the road [-1.75, left_bound] reachable from ``x0`` [m].

    An independent reference for the start's recoverability: IPOPT on the nonlinear RK4 model
    (the exact corners, no linearisation, no soft constraints) over the first ``steps`` knots,
    with the actuator limits; ``braking=False`` holds the speed (steering alone). IPOPT finds a
    local minimum, so the figure is an upper bound on the true one; it is re-checked by the
    rollout of IPOPT's own inputs (a certificate, whatever IPOPT reports).
    """
    import casadi as ca

    from planner.mpc import body_lateral_extent

    step = KinematicBicycle(PARAMS, "frenet").discrete_function(0.1)
    opti = ca.Opti()
    x, u, worst = opti.variable(5, steps + 1), opti.variable(2, steps), opti.variable()
    opti.subject_to(x[:, 0] == x0)
    decel = PARAMS.max_emergency_decel_mps2 if braking else 0.0
    accel = PARAMS.max_accel_mps2 if braking else 0.0
    for k in range(steps):
        opti.subject_to(x[:, k + 1] == step(x[:, k], u[:, k], 0.0))
        opti.subject_to(opti.bounded(-decel, u[0, k], accel))
        opti.subject_to(opti.bounded(-PARAMS.max_steer_rate_radps, u[1, k], PARAMS.max_steer_rate_radps))
        opti.subject_to(opti.bounded(-PARAMS.max_steer_rad, x[4, k + 1], PARAMS.max_steer_rad))
    for k in range(steps + 1):
        for along in (PARAMS.body_front_m, -PARAMS.rear_overhang_m):
            lateral = x[1, k] + along * ca.sin(x[2, k])
            opti.subject_to(lateral - PARAMS.half_width_m * ca.cos(x[2, k]) >= -1.75 - worst)
            opti.subject_to(lateral + PARAMS.half_width_m * ca.cos(x[2, k]) <= left_bound + worst)
    opti.minimize(worst + 1e-6 * ca.sumsqr(u))
    opti.set_initial(x, np.tile(x0[:, None], (1, steps + 1)))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    try:
        inputs = np.atleast_2d(opti.solve().value(u)).T
    except RuntimeError:
        return float("inf")
    rollout = limited_rollout(KinematicBicycle(PARAMS, "frenet"), x0, inputs, 0.1, 0.0)
    right, left = body_lateral_extent(rollout, PARAMS)
    return float(max((-1.75 - right).max(), (left - left_bound).max()))


def _worst_rollout_violation(x0: np.ndarray, envelope: Envelope, steps: int) -> tuple[float, Plant]:
    """Closed loop of the planner's MPC from ``x0``, no cycle falling back.

    Returns the largest distance by which the nonlinear rollout of a plan's inputs takes the body
    outside ``envelope`` [m], and the plant after the last step.
    """
    from planner import PlannerSettings

    mpc = MpcController(PARAMS, PlannerSettings().mpc)
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), x0, PlantSettings(dt_s=0.1), 0.0)
    worst = 0.0
    for _ in range(steps):
        state = plant.state.copy()
        plan = mpc.solve(state, envelope, 0.0, 10.0)
        assert not plan.fallback
        rollout = limited_rollout(mpc.qp.model, state, plan.inputs, 0.1, 0.0)
        worst = max(worst, float(envelope_violation(rollout, envelope, PARAMS)[0].max()))
        plant.step(plan.first_input)
    return worst, plant


@settings(max_examples=12, deadline=None)
@given(
    hazard_s=st.floats(35.0, 60.0),
    hazard_length=st.floats(3.0, 10.0),
    right_bound=st.floats(-1.2, 0.6),
    left_bound=st.floats(3.0, 5.25),
    speed_cap=st.floats(6.0, 11.0),
    d0=st.floats(-0.5, 0.8),
    heading0=st.floats(-0.2, 0.2),
)
# Found by hypothesis: a start 14 cm inside the road edge, heading 0.19 rad towards it at 9 m/s.
# No admissible input keeps that body inside (best 2.5 cm outside with emergency braking, see
# the regression test below); the generator now rejects it.
@example(hazard_s=35.0, hazard_length=3.0, right_bound=0.0, left_bound=3.0, speed_cap=6.0,
         d0=0.0, heading0=-0.1875)
# Found by hypothesis too, feasible: an unpolished OSQP plan whose inputs, driven through the
# QP's own dynamics, left the body 1.05 cm outside at the horizon's end (its states were inside).
@example(hazard_s=35.0, hazard_length=5.0, right_bound=0.59375, left_bound=3.0, speed_cap=7.5,
         d0=0.0, heading0=0.0)
# And this one: the speed cap slowed a plan by 0.17 m at the horizon's end, beside the falling
# ramp after the hazard, where the QP held the corridor of the linearisation point's positions:
# 1.7 cm outside in a single round (MpcSettings.relinearize_tolerance_m).
@example(hazard_s=35.375, hazard_length=3.0, right_bound=0.5, left_bound=3.0, speed_cap=6.5,
         d0=0.0, heading0=0.0)
def test_planned_footprint_stays_inside_random_feasible_envelopes_from_heading_errors(
        hazard_s: float, hazard_length: float, right_bound: float, left_bound: float,
        speed_cap: float, d0: float, heading0: float) -> None:
    """The nonlinear rollout of every plan's inputs keeps the body inside within 1 cm.

    Feasible means: (i) the start can be kept inside the road by steering alone at its speed
    (checked by :func:`_best_road_violation`: a start inside the road but heading towards an
    edge faster than the steering-rate limit can turn it is not, whatever the controller);
    (ii) the corridor leaves the car at least 0.55 m of room beside the hazard, reached over
    15 m ramps (slope <= 0.16, well inside the car's turning ability at the speed cap).
    Settings are the planner's (OSQP without polishing, PIQP hand-over).
    """
    from planner.mpc import body_lateral_extent

    envelope = _random_envelope(hazard_s, hazard_length, right_bound, left_bound, speed_cap)
    x0 = np.array([0.0, d0, heading0, 9.0, 0.0])
    right, left = body_lateral_extent(x0[None], PARAMS)
    assume(right[0] >= -1.75 and left[0] <= left_bound)  # cheap pre-check before IPOPT
    assume(_best_road_violation(x0, left_bound, braking=False) <= 0.0)
    worst, plant = _worst_rollout_violation(x0, envelope, 90)
    assert worst <= 0.01
    assert plant.state[0] > hazard_s + 0.5 * hazard_length  # it did pass the hazard


def test_unrecoverable_heading_error_is_infeasible_and_the_plan_stays_near_the_best_recovery() -> None:
    """The counterexample hypothesis found is infeasible, and the MPC is near the best it allows.

    From d = 0 with heading error -0.1875 rad at 9 m/s the front-right corner is 14 cm inside
    the road edge and drifts out at 1.7 m/s; the steering rate limit (0.6 rad/s) turns it back
    too late: the best admissible recovery (IPOPT, exact model) leaves 2.5 cm with emergency
    braking and more by steering alone. The plan's rollout must not be worse than steering
    alone by more than 2 mm (it does not brake hard to save a centimetre: with L1 slack
    weight 100 a centimetre costs 1, an emergency stop far more in speed tracking).
    """
    x0 = np.array([0.0, 0.0, -0.1875, 9.0, 0.0])
    with_braking = _best_road_violation(x0, 3.0, braking=True)
    steering_only = _best_road_violation(x0, 3.0, braking=False)
    assert 0.01 < with_braking <= steering_only
    envelope = _random_envelope(35.0, 3.0, 0.0, 3.0, 6.0)
    worst, _ = _worst_rollout_violation(x0, envelope, 15)
    assert worst <= steering_only + 0.002


@pytest.mark.parametrize("backend", ["osqp", "osqp-piqp"])
def test_good_states_after_bad_ones_are_planned_at_once_without_reset(backend: str) -> None:
    """Steering at 10 rad, then an ego 1e6 m off the road, then good states again.

    The plans made from the bad states cannot be trusted as linearisation point or warm start;
    the first good cycle starts cold, so none of the good cycles is a fallback.
    """
    from dataclasses import replace

    from planner import PlannerSettings

    mpc = MpcController(PARAMS, replace(PlannerSettings().mpc, backend=backend))
    envelope = hazard_envelope()
    good = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
    assert not mpc.solve(good, envelope, 0.0, 12.0).fallback
    mpc.solve(np.array([1.0, 0.0, 0.0, 10.0, 10.0]), envelope, 0.0, 12.0)
    mpc.solve(np.array([2.0, 1e6, 0.0, 10.0, 0.0]), envelope, 0.0, 12.0)
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([3.0, 0.0, 0.0, 10.0, 0.0]),
                  PlantSettings(dt_s=0.1), 0.0)
    plans = []
    for _ in range(20):
        plans.append(mpc.solve(plant.state.copy(), envelope, 0.0, 12.0))
        plant.step(plans[-1].first_input)
    assert not any(p.fallback for p in plans)
    assert mpc.previous_plan is plans[-1]


@pytest.mark.parametrize("jit", [True, False])
@pytest.mark.parametrize("rate_error", [0.0, 1e-3, 1e-2])
def test_dynamics_gap_matches_a_sparse_triangular_solve(rate_error: float, jit: bool) -> None:
    """The states implied by a solution's inputs (the compiled roll-out, C or interpreted)
    agree with SciPy's sparse triangular solve of the same dynamics rows, also for inputs the
    solution's states do not match (a steering-rate error on every step)."""
    from dataclasses import replace

    from scipy.sparse.linalg import spsolve_triangular

    from planner import PlannerSettings

    mpc = MpcController(PARAMS, replace(PlannerSettings().mpc, jit=jit))
    envelope = _random_envelope(40.0, 5.0, 0.5, 3.0, 8.0)
    state = np.array([0.0, 0.3, 0.05, 9.0, 0.0])
    plan = mpc.solve(state, envelope, 0.0, 10.0)
    qp = mpc.qp.update(state, np.asarray(plan.states), np.asarray(plan.inputs), 0.0, envelope,
                       10.0, None, np.zeros(2))
    assert mpc._backend is not None  # the first solve made it
    x = mpc._backend.solve(qp).x
    assert x is not None
    z = x.copy()
    lay = mpc.layout
    lay.inputs(z)[:, 1] += rate_error
    rows = qp.A[:lay.row_fp]
    states = spsolve_triangular(rows[:, :lay.u0].tocsr(),
                                qp.lower[:lay.row_fp] - rows[:, lay.u0:] @ z[lay.u0:], lower=True)
    implied = z.copy()
    implied[:lay.u0] = states
    corners = (qp.A @ implied)[lay.row_fp:lay.row_speed]
    reference = max(0.0, float(np.maximum(qp.lower[lay.row_fp:lay.row_speed] - corners,
                                          corners - qp.upper[lay.row_fp:lay.row_speed]).max()))
    assert mpc._dynamics_gap(z) == pytest.approx(reference, abs=1e-9)
    if rate_error >= 1e-2:
        assert reference > 0.01  # a steering error the plan's own states hide


def test_a_constant_curvature_plans_as_the_same_curvature_function() -> None:
    """The planner hands straight roads a number; the plans equal those of kappa(s) = 0."""
    envelope = hazard_envelope(road_length_m=200.0)
    state = np.array([20.0, 0.1, 0.02, 9.0, 0.0])
    number, function = (MpcController(PARAMS, MpcSettings(horizon_steps=30)) for _ in range(2))
    for _ in range(3):
        a = number.solve(state, envelope, 0.0, 10.0)
        b = function.solve(state, envelope, lambda s: np.zeros_like(s), 10.0)
        np.testing.assert_array_equal(a.states, b.states)
        state = a.states[1]


@pytest.mark.parametrize("state", [[3.0, 0.2, 0.05, 9.0, 0.01], [0.0, -0.4, -0.1, 0.0, -0.3]])
@pytest.mark.parametrize("kappa", [0.0, 0.01])
def test_compiled_coasting_equals_the_python_rollout_of_zero_inputs(state: list[float],
                                                                     kappa: float) -> None:
    model = KinematicBicycle(PARAMS, "frenet")
    x0 = np.array(state)
    got = np.asarray(coasting_function(model, 30, 0.1)(x0, kappa))
    np.testing.assert_allclose(got, limited_rollout(model, x0, np.zeros((30, 2)), 0.1, kappa),
                               rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("state", [[0.0, 0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 5.0, 1.2]])
def test_coasting_outside_the_compiled_case_is_the_limited_rollout(state: list[float]) -> None:
    """Reversing or steering past the limit: the limits act, so the Python rollout is used."""
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=20))
    x0 = np.array(state)
    want = limited_rollout(mpc.qp.model, x0, np.zeros((20, 2)), 0.1, 0.0)
    np.testing.assert_array_equal(mpc._coasting(x0, 0.0), want)
    assert want[1:, 3].min() >= 0.0 and np.abs(want[1:, 4]).max() <= PARAMS.max_steer_rad


def test_the_solver_is_set_up_at_reset_silently_and_plans_as_one_set_up_on_the_first_qp(
        capfd: pytest.CaptureFixture[str]) -> None:
    settings = MpcSettings(horizon_steps=20, backend="osqp-piqp")
    ready = MpcController(PARAMS, settings)
    ready.reset()
    # PIQP prints a warning for rows without a finite bound, which a nominal QP must not have
    assert capfd.readouterr() == ("", "")
    lazy = MpcController(PARAMS, settings)
    lazy._backend = None  # set up on the first QP itself, as a solve without a set-up does
    state = np.array([20.0, 0.3, 0.0, 9.0, 0.0])
    first = ready.solve(state, hazard_envelope(), 0.0, 12.0)
    want = lazy.solve(state, hazard_envelope(), 0.0, 12.0)
    assert first.status == want.status == "solved"
    np.testing.assert_allclose(first.states, want.states, atol=2e-3)


_CRUISE = hazard_envelope(passing_speed_mps=10.0, cruise_speed_mps=10.0)


def _band(upper_after_25_m: float) -> Envelope:
    """The cruise corridor with the speed limited to ``upper_after_25_m`` past 25 m."""
    return Envelope(_CRUISE.s_m, _CRUISE.lateral_lower_m, _CRUISE.lateral_upper_m,
                    np.zeros_like(_CRUISE.s_m), np.where(_CRUISE.s_m > 25.0, upper_after_25_m, 12.0))


class _HandoverSpeeds(TypedDict, total=False):
    """The hand-over thresholds :func:`_cruising` may set (fields of :class:`MpcSettings`)."""

    direct_handover_speed_mps: float
    direct_handover_speed_after_handover_mps: float


def _cruising(**settings: Unpack[_HandoverSpeeds]) -> tuple[MpcController, np.ndarray]:
    """An ``osqp-piqp`` controller (N = 30) after five cycles at 10 m/s, and the state it reached."""
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=30, backend="osqp-piqp", **settings))
    state = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
    for _ in range(5):
        state = mpc.solve(state, _CRUISE, 0.0, 10.0).states[1]
    return mpc, state


@require_extra("piqp")
def test_a_speed_band_dropping_under_the_plan_goes_to_piqp_at_once() -> None:
    """An emergency stop begins: PIQP solves the cycle without OSQP's attempt, and agrees with it."""
    plans = {}
    for label, threshold in (("at once", 1.0), ("osqp first", 1e9)):
        mpc, state = _cruising(direct_handover_speed_mps=threshold)
        plans[label] = mpc.solve(state, _band(0.5), 0.0, 10.0)
    at_once, first = plans["at once"], plans["osqp first"]
    assert at_once.detail == "piqp" and at_once.iterations < 60
    assert first.iterations > at_once.iterations
    assert first.status == at_once.status == "solved"
    np.testing.assert_allclose(at_once.states[:, :2], first.states[:, :2], atol=0.01)


@require_extra("piqp")
def test_right_after_a_hand_over_a_small_move_of_the_speed_band_goes_to_piqp_at_once() -> None:
    """While a manoeuvre goes on (OSQP on its short limit), 0.2 m/s is enough; before, it is not."""
    outcomes: dict[str, tuple[Plan, int, int]] = {}
    for label, threshold in (("at once", 0.01), ("osqp first", 1e9)):
        mpc, state = _cruising(direct_handover_speed_after_handover_mps=threshold)
        backend = mpc._backend
        assert isinstance(backend, OsqpPiqpBackend) and not backend.after_handover
        plan = mpc.solve(state, _band(9.5), 0.0, 10.0)  # a drop of 0.5 m/s: not at once yet
        assert plan.detail != "piqp" or plan.iterations > MpcSettings().max_iter_after_handover
        plan = mpc.solve(plan.states[1], _band(5.0), 0.0, 10.0)  # a manoeuvre begins
        assert plan.detail == "piqp" and backend.after_handover
        osqp_calls: list[int] = []
        osqp_solve = backend._osqp.solve
        backend._osqp.solve = (lambda *args, _solve=osqp_solve, _calls=osqp_calls:
                               _calls.append(1) or _solve(*args))
        handovers = backend.handovers
        plan = mpc.solve(plan.states[1], _band(4.8), 0.0, 10.0)  # and goes on
        outcomes[label] = plan, backend.handovers - handovers, len(osqp_calls)
    at_once, handed, osqp_ran = outcomes["at once"]
    assert at_once.detail == "piqp" and handed == 1 and osqp_ran == 0
    first, _, osqp_ran = outcomes["osqp first"]
    assert osqp_ran == 1
    assert first.status == at_once.status == "solved"
    np.testing.assert_allclose(at_once.states[:, :2], first.states[:, :2], atol=0.01)


def _cold_plan(x0: np.ndarray, envelope: Envelope, tolerance_m: float) -> tuple[int, np.ndarray]:
    """QPs solved by a new planner MPC's first cycle from ``x0``, and its plan's states."""
    from dataclasses import replace

    from planner import PlannerSettings

    mpc = MpcController(PARAMS, replace(PlannerSettings().mpc, cold_start_tolerance_m=tolerance_m))
    solved: list[int] = []
    mpc.qp_capture = lambda qp, x, y: solved.append(1)
    plan = mpc.solve(x0, envelope, 0.0, 10.0)
    assert not plan.fallback
    return len(solved), plan.states


@pytest.mark.parametrize(("x0", "hazard", "rounds"), [
    # Cruising in the lane: the first solve from the coasting rollout ends at OSQP's first
    # termination check within tolerance (every 7 iterations, 5.4 cm from the rollout), the
    # second moves the plan by 3.4 cm, under the tolerance: two solves.
    (np.array([0.0, 0.0, 0.0, 10.0, 0.0]), False, 2),
    (np.array([0.0, 0.6, 0.2, 10.0, 0.0]), False, 3),  # heading for the edge: every round
    (np.array([0.0, 0.0, 0.0, 10.0, 0.0]), True, 3),  # a hazard ahead to slow down for
])
def test_a_cold_start_stops_re_linearising_once_a_solve_barely_moves_the_plan(
        x0: np.ndarray, hazard: bool, rounds: int) -> None:
    envelope = (_random_envelope(40.0, 6.0, -0.3, 3.0, 8.0) if hazard
                else Envelope.constant(-20.0, 300.0, -1.75, 1.75, 0.0, 13.0))
    early, early_states = _cold_plan(x0, envelope, 0.05)
    full, full_states = _cold_plan(x0, envelope, 0.0)
    assert (early, full) == (rounds, 3)
    # What the skipped solve would have changed: less than the tolerance, at every knot.
    assert np.abs(early_states[:, :2] - full_states[:, :2]).max() < 0.05


@pytest.mark.parametrize("name", ["cold_start_tolerance_m", "relinearize_tolerance_m",
                                  "relinearize_max_move_m"])
@pytest.mark.parametrize("value", [-0.01, float("nan")])
def test_the_re_linearisation_tolerances_are_validated(name: str, value: float) -> None:
    with pytest.raises(InvalidInputError, match=name):
        MpcSettings(**{name: value})  # type: ignore[arg-type]


def test_a_plan_that_moved_along_the_road_and_left_the_corridor_there_is_solved_again() -> None:
    """The second round runs when the rule asks for it, and puts the plan back inside.

    The footprint test's third example: a speed cap ahead slows the plan, which lands behind
    the positions its corridor was looked up at, beside the falling ramp after the hazard.
    """
    from planner import PlannerSettings

    envelope = _random_envelope(35.375, 3.0, 0.5, 3.0, 6.5)
    worst, second_rounds = {}, {}
    solves: list[int] = []
    for tolerance in (0.1, 1e9):
        mpc = MpcController(PARAMS, replace(PlannerSettings().mpc, relinearize_tolerance_m=tolerance))
        plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([0.0, 0.0, 0.0, 9.0, 0.0]),
                      PlantSettings(dt_s=0.1), 0.0)
        mpc.qp_capture = lambda qp, z, y: solves.append(1)
        worst[tolerance], second_rounds[tolerance] = 0.0, 0
        for cycle in range(12):
            before = len(solves)
            plan = mpc.solve(plant.state.copy(), envelope, 0.0, 10.0)
            if cycle > 0:  # the first is a cold start, with rounds of its own
                second_rounds[tolerance] += len(solves) - before - 1
            outside = envelope_violation(plan.states, envelope, PARAMS)[0] - plan.slack
            worst[tolerance] = max(worst[tolerance], float(outside.max()))
            plant.step(plan.first_input)
    assert second_rounds[1e9] == 0 and worst[1e9] > 0.01
    # Inside within the planner's 1 cm (the footprint test's bound). A plan that moved less than
    # the 0.1 m is not checked again: here one that moved 6.6 cm ends 8.0 mm outside with the
    # planner's corner-row weight for OSQP (2), one that moved 4.6 cm 4.3 mm without it.
    assert second_rounds[0.1] >= 1 and worst[0.1] <= 0.01
