"""The MPC's per-cycle work outside the solver against independent references.

The compiled consistency check (a sparse triangular solve), the warm start's shifts (block by
block) and the lateral reference (knot by knot).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.linalg import spsolve_triangular

from constraints import Envelope
from planner.mpc import (
    MpcController,
    MpcQp,
    MpcSettings,
    QpBackend,
    QpData,
    QpLayout,
    QpSolution,
    shift_blocks,
)
from preempt_base import InvalidInputError
from vehicle import VehicleParams

PARAMS = VehicleParams()
HORIZON = 25
_QPS: dict[bool, MpcQp] = {}


def _qp(jit: bool) -> MpcQp:
    """One builder per compilation mode (built once: compiling takes a second)."""
    if jit not in _QPS:
        _QPS[jit] = MpcQp(PARAMS, MpcSettings(horizon_steps=HORIZON, jit=jit))
    return _QPS[jit]


def _reference_gap(qp: QpData, lay: QpLayout, z: np.ndarray) -> float:
    """The corner rows' worst violation by the states SciPy solves from ``z``'s inputs.

    The initial-state and dynamics rows ``[:row_fp]`` are a lower block-triangular system in
    the states (their lower and upper bounds are equal); solved for the states with the rest
    of ``z`` fixed, the corner rows are then evaluated through ``A`` itself.
    """
    rows = sp.csr_matrix(qp.A[:lay.row_fp])
    states = spsolve_triangular(rows[:, :lay.u0].tocsr(),
                                qp.lower[:lay.row_fp] - rows[:, lay.u0:] @ z[lay.u0:], lower=True)
    implied = z.copy()
    implied[:lay.u0] = states
    corners = (qp.A @ implied)[lay.row_fp:lay.row_speed]
    gap = np.maximum(qp.lower[lay.row_fp:lay.row_speed] - corners,
                     corners - qp.upper[lay.row_fp:lay.row_speed])
    return max(0.0, float(gap.max()))


@st.composite
def corridors(draw: st.DrawFn) -> Envelope:
    """A corridor with a narrowing on either side, possibly crossed by the body, or none."""
    if draw(st.booleans()):
        return Envelope.unbounded(-50.0, 300.0)
    s = np.arange(-50.0, 300.0, 1.0)
    start = draw(st.floats(0.0, 60.0))
    length = draw(st.floats(1.0, 20.0))
    right = np.interp(s, [start - 10.0, start, start + length, start + length + 10.0],
                      [-1.75, draw(st.floats(-1.75, 1.0)), draw(st.floats(-1.75, 1.0)), -1.75])
    left = np.interp(s, [start, start + length], [draw(st.floats(1.0, 5.0)),
                                                 draw(st.floats(1.0, 5.0))])
    speed = np.full_like(s, draw(st.floats(3.0, 20.0)))
    return Envelope(s, right, left, np.zeros_like(s), speed)


@settings(max_examples=60, deadline=None)
@given(
    jit=st.booleans(),
    envelope=corridors(),
    state=st.tuples(st.floats(-5.0, 5.0), st.floats(-1.5, 1.5), st.floats(-0.4, 0.4),
                    st.floats(0.0, 15.0), st.floats(-0.5, 0.5)),
    curvature=st.floats(-0.05, 0.05),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.0, 1.0),
)
def test_implied_corner_gap_matches_a_sparse_triangular_solve(
        jit: bool, envelope: Envelope, state: tuple[float, ...], curvature: float, seed: int,
        spread: float) -> None:
    """Random linearisation points, inputs, slack and states (which the gap must ignore).

    The linearisation trajectory's first knot is off the measured state too: the roll-out
    starts from the initial-state row, not from the linearisation point.
    """
    qp = _qp(jit)
    lay = qp.layout
    rng = np.random.default_rng(seed)
    x0 = np.array(state)
    n = lay.N
    # A linearisation trajectory near a straight drive, perturbed by ``spread``.
    x_lin = np.tile(x0, (n + 1, 1))
    x_lin[:, 0] += x0[3] * 0.1 * np.arange(n + 1)
    x_lin += spread * rng.normal(0.0, [0.5, 0.3, 0.1, 1.0, 0.1], (n + 1, 5))
    u_lin = spread * rng.normal(0.0, [1.0, 0.2], (n, 2))
    data = qp.update(x0, x_lin, u_lin, curvature, envelope, 10.0, None, np.zeros(2))
    z = np.zeros(lay.n_variables)
    lay.states(z)[:] = rng.normal(0.0, 1.0, (n + 1, 5))  # ignored: the inputs imply the states
    lay.inputs(z)[:] = rng.normal(0.0, [2.0, 0.3], (n, 2))
    lay.lateral_slack(z)[:] = np.abs(rng.normal(0.0, spread, n))
    lay.speed_slack(z)[:] = np.abs(rng.normal(0.0, 1.0, n))
    reference = _reference_gap(data, lay, z)
    assert qp.implied_corner_gap(z) == pytest.approx(reference, abs=1e-9, rel=0.0)


@pytest.mark.parametrize("jit", [True, False])
def test_a_plan_that_meets_its_rows_has_no_gap_and_a_steering_error_opens_one(jit: bool) -> None:
    """States that satisfy the dynamics rows exactly, inside the corridor: gap 0; a 0.05 rad/s
    steering-rate error on every step puts the horizon's end outside a 3.5 m corridor."""
    qp = _qp(jit)
    lay, n = qp.layout, qp.N
    x0 = np.array([0.0, 0.0, 0.0, 10.0, 0.0])
    x_lin = np.tile(x0, (n + 1, 1))
    x_lin[:, 0] = 1.0 * np.arange(n + 1)
    ends = np.array([-50.0, 300.0])
    lane = Envelope(ends, np.full(2, -1.75), np.full(2, 1.75), np.zeros(2), np.full(2, 20.0))
    data = qp.update(x0, x_lin, np.zeros((n, 2)), 0.0, lane, 10.0, None, np.zeros(2))
    z = np.zeros(lay.n_variables)
    lay.states(z)[:] = x_lin - np.array([x0[0], 0, 0, 0, 0])
    assert np.abs((data.A @ z - data.lower)[:lay.row_fp]).max() < 1e-12  # the rows hold
    assert qp.implied_corner_gap(z) == 0.0
    lay.inputs(z)[:, 1] = 0.05
    reference = _reference_gap(data, lay, z)
    assert reference > 0.1
    assert qp.implied_corner_gap(z) == pytest.approx(reference, abs=1e-9, rel=0.0)


def test_a_decision_vector_of_the_wrong_size_is_rejected() -> None:
    qp = _qp(False)
    with pytest.raises(InvalidInputError, match=r"z must have shape \(\d+,\), got \(3,\)"):
        qp.implied_corner_gap(np.zeros(3))


@pytest.mark.parametrize("horizon", [1, 4, 50])
def test_layout_shifts_equal_the_block_by_block_shift(horizon: int) -> None:
    layout = QpLayout(horizon)
    rng = np.random.default_rng(horizon)
    z, y = rng.normal(size=layout.n_variables), rng.normal(size=layout.n_constraints)
    np.testing.assert_array_equal(layout.shift_primal(z), shift_blocks(z, layout.primal_blocks))
    np.testing.assert_array_equal(layout.shift_dual(y), shift_blocks(y, layout.dual_blocks))
    assert not np.shares_memory(layout.shift_dual(y), y)


def _reference_lateral(lo: float, hi: float, ref: float, half_width: float) -> float:
    """One knot of the lateral reference: clipped into the room the body leaves, or the centre."""
    low, high = lo + half_width, hi - half_width
    if low <= high:
        return min(max(ref, low), high)
    if np.isfinite(low) and np.isfinite(high):
        return 0.5 * (low + high)
    return ref



@settings(max_examples=80, deadline=None)
@given(lower=st.lists(st.one_of(st.floats(-3.0, 3.0), st.just(-np.inf)), min_size=HORIZON,
                      max_size=HORIZON),
       upper=st.lists(st.one_of(st.floats(-3.0, 3.0), st.just(np.inf)), min_size=HORIZON,
                      max_size=HORIZON),
       given_ref=st.one_of(st.none(), st.lists(st.floats(-3.0, 3.0), min_size=HORIZON + 1,
                                               max_size=HORIZON + 1)))
def test_lateral_reference_matches_a_knot_by_knot_reference(
        lower: list[float], upper: list[float], given_ref: list[float] | None) -> None:
    """Also where the corridor is narrower than the body (then its centre, or the reference
    where one side is open); the default rule is the corridor's centre where both sides are
    bounded, else the preferred offset."""
    qp = _qp(False)
    lo, hi = np.array(lower), np.array(upper)
    ref = np.array(given_ref) if given_ref is not None else None
    result = qp.lateral_reference(lo, hi, ref)
    offset, half = qp.settings.lateral_offset_m, PARAMS.half_width_m
    assert qp.settings.lateral_reference == "centre"
    for k in range(HORIZON):
        if ref is not None:
            wanted = float(ref[k + 1])
        elif np.isfinite(lo[k]) and np.isfinite(hi[k]):
            wanted = 0.5 * (lo[k] + hi[k])
        else:
            wanted = offset
        assert result[k] == _reference_lateral(lo[k], hi[k], wanted, half)


@pytest.mark.parametrize("refine", [0, 25])
def test_solutions_failing_the_check_are_refined_or_handed_to_piqp(refine: int) -> None:
    """Every plan passes the check: OSQP refined within the cap, else PIQP's (never refined at 0)."""
    from vehicle import KinematicBicycle, Plant, PlantSettings

    mpc_settings = MpcSettings(horizon_steps=30, backend="osqp-piqp", polishing=False, max_iter=200,
                               consistency_tolerance_m=1e-3, consistency_refine_iterations=refine)
    mpc = MpcController(PARAMS, mpc_settings)
    passed: list[tuple[str, float]] = []
    inner = mpc._consistent

    def recorded(backend: QpBackend, qp: QpData, solution: QpSolution) -> QpSolution:
        out = inner(backend, qp, solution)
        passed.append((out.detail, mpc._dynamics_gap(out.x) if out.x is not None else np.nan))
        return out

    mpc._consistent = recorded  # type: ignore[method-assign]
    # A stretch narrower than the car: the corner slack is active there, which is where ADMM's
    # dynamics residuals put the driven body outside its rows.
    s = np.arange(0.0, 200.0, 0.5)
    narrow = (s > 40.0) & (s < 60.0)
    envelope = Envelope(s, np.where(narrow, -0.4, -1.75), np.where(narrow, 0.6, 5.25), np.zeros_like(s),
                        np.full_like(s, 12.0))
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([20.0, 0.0, 0.0, 9.0, 0.0]),
                  PlantSettings(dt_s=0.1))
    for _ in range(60):
        plant.step(mpc.solve(plant.state.copy(), envelope, 0.0, 10.0).first_input)
    details = [d for d, _ in passed]
    assert passed, "the loose tolerances must produce solutions that fail the check"
    assert ("refined" in details) == (refine > 0)
    for detail, gap in passed:
        assert detail in ("refined", "piqp")
        if detail == "refined":
            assert gap <= mpc_settings.consistency_tolerance_m
