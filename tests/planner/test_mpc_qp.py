"""The MPC's QP pieces against independent references: Jacobians, corridor look-up, LQR, layout."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import Envelope
from planner.mpc import (
    CORRIDOR_KNOTS,
    STRETCH_KNOTS,
    AssemblyInput,
    LateralReference,
    MpcQp,
    MpcSettings,
    QpLayout,
    corridor_over_body,
)
from planner.mpc.qp import QpData, _affine_step, bounds_at
from preempt_base import InvalidInputError
from vehicle import VehicleParams

PARAMS = VehicleParams()


def test_linearised_step_matches_finite_differences_of_the_model() -> None:
    """A_k, B_k, c_k of the assembly's step kernel reproduce central differences of the RK4 step."""
    qp = MpcQp(PARAMS, MpcSettings(horizon_steps=3, jit=False))
    step_function = _affine_step(qp.model, 0.1)
    rng = np.random.default_rng(3)
    kappa, h = 0.01, 1e-6

    def step(xx: np.ndarray, uu: np.ndarray) -> np.ndarray:
        return qp.model.step(xx, uu, 0.1, kappa)

    for _ in range(3):
        x = np.array([rng.uniform(0, 10), rng.normal(0, 0.5), rng.normal(0, 0.2), rng.uniform(3, 15),
                      rng.normal(0, 0.1)])
        u = rng.normal(0, 1, 2)
        a, b, c = (np.asarray(m) for m in step_function(x, u, kappa))
        a_fd = np.column_stack([(step(x + h * e, u) - step(x - h * e, u)) / (2 * h) for e in np.eye(5)])
        b_fd = np.column_stack([(step(x, u + h * e) - step(x, u - h * e)) / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(a, a_fd, atol=1e-6)
        np.testing.assert_allclose(b, b_fd, atol=1e-6)
        np.testing.assert_allclose(a @ x + b @ u + c.ravel(), step(x, u), atol=1e-12)


@st.composite
def envelopes(draw: st.DrawFn) -> Envelope:
    count = draw(st.integers(1, 12))
    s = np.cumsum(draw(st.lists(st.floats(0.2, 8.0), min_size=count, max_size=count)))
    bound = st.one_of(st.floats(-5, 5), st.sampled_from([np.inf, -np.inf]))
    lat_lo, lat_hi, v_lo, v_hi = (np.array(draw(st.lists(bound, min_size=count, max_size=count)))
                                  for _ in range(4))
    return Envelope(s, lat_lo, lat_hi, v_lo, v_hi)


@settings(max_examples=60, deadline=None)
@given(envelopes(), st.lists(st.floats(-10.0, 80.0), min_size=1, max_size=8))
def test_bounds_and_corridor_match_dense_sampling(envelope: Envelope, positions: list[float]) -> None:
    """One-search interpolation equals Envelope.at; the body-span extremes equal dense sampling,
    with a speed band crossed over the body dropped to its upper bound."""
    s = np.array(positions)
    np.testing.assert_allclose(bounds_at(envelope, s), np.array(envelope.at(s)), atol=1e-9)
    rear, front = 0.95, 3.75
    got = corridor_over_body(envelope, s, rear, front)
    for j, x in enumerate(s):
        knots = envelope.s_m[(envelope.s_m > x - rear) & (envelope.s_m < x + front)]
        grid = np.concatenate([np.linspace(x - rear, x + front, 401), knots])
        lo, hi, vlo, vhi = envelope.at(grid)
        for value, expected in zip((got[0][j], got[1][j], got[2][j], got[3][j]),
                                   (lo.max(), hi.min(), min(vlo.max(), vhi.min()), vhi.min()),
                                   strict=True):
            assert value == pytest.approx(expected, abs=1e-9)


def test_terminal_weight_solves_the_riccati_equation() -> None:
    """The terminal weight equals SciPy's DARE solution for the (d, psi, v, steer) dynamics."""
    st_ = MpcSettings(horizon_steps=5, jit=False)
    qp = MpcQp(PARAMS, st_)
    weight = qp.terminal_weight(10.0, 0.0)
    _, a, b = (np.asarray(m) for m in qp.model.linearization_function(0.1)(
        np.array([0.0, 0.0, 0.0, 10.0, 0.0]), np.zeros(2), 0.0))
    q = np.diag([st_.weight_lateral, st_.weight_heading, st_.weight_speed, st_.weight_steer])
    r = np.diag([st_.weight_accel, st_.weight_steer_rate])
    expected = scipy.linalg.solve_discrete_are(a[1:, 1:], b[1:, :], q, r)
    np.testing.assert_allclose(weight, expected, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("key", [(1.0, 0.0), (10.0, 0.0), (22.5, 0.0), (8.0, 0.01)])
def test_terminal_weight_is_python_controls_dlqr_bit_for_bit(key: tuple[float, float]) -> None:
    """SciPy is called as python-control's ``dlqr`` calls it: the same cost-to-go, to the bit.

    Covers the table read from the per-machine cache (speeds on a straight road) and a
    weight solved on request (on a curve).
    """
    control = pytest.importorskip("control")
    st_ = MpcSettings(horizon_steps=5, jit=False)
    qp = MpcQp(PARAMS, st_)
    _, a, b = (np.asarray(m) for m in qp.model.linearization_function(st_.dt_s)(
        np.array([0.0, 0.0, 0.0, key[0], 0.0]), np.zeros(2), key[1]))
    q = np.diag([st_.weight_lateral, st_.weight_heading, st_.weight_speed, st_.weight_steer])
    r = np.diag([st_.weight_accel, st_.weight_steer_rate])
    _, weight, _ = control.dlqr(a[1:, 1:], b[1:, :], q, r)
    np.testing.assert_array_equal(qp.terminal_weight(*key), 0.5 * (weight + weight.T))


def test_layout_shift_moves_every_block_by_one_knot() -> None:
    layout = QpLayout(4)
    z = np.arange(layout.n_variables, dtype=float)
    shifted = layout.shift_primal(z)
    np.testing.assert_array_equal(layout.states(shifted)[:-1], layout.states(z)[1:])
    np.testing.assert_array_equal(layout.states(shifted)[-1], layout.states(z)[-1])
    np.testing.assert_array_equal(layout.inputs(shifted)[:-1], layout.inputs(z)[1:])
    np.testing.assert_array_equal(layout.lateral_slack(shifted)[:-1], layout.lateral_slack(z)[1:])


def test_hessian_is_positive_definite() -> None:
    """The position regularisation keeps the Hessian non-singular."""
    qp = MpcQp(PARAMS, MpcSettings(horizon_steps=6, jit=False))
    qp.update(np.array([0.0, 0.0, 0.0, 10.0, 0.0]), np.tile([0.0, 0, 0, 10, 0], (7, 1)),
              np.zeros((6, 2)), 0.0, Envelope.unbounded(-10.0, 100.0), 10.0, None, np.zeros(2))
    upper = qp.P.toarray()
    full = upper + upper.T - np.diag(np.diag(upper))
    assert np.linalg.eigvalsh(full).min() > 0.0


@pytest.mark.parametrize(("field", "value", "match"), [
    ("horizon_steps", 1, "horizon_steps"),
    ("dt_s", 0.0, "dt_s"),
    ("sqp_iterations", 0, "sqp_iterations"),
    ("lateral_reference", "left", "lateral_reference"),
    ("weight_lateral", -1.0, "weight_lateral"),
    ("max_iter", 0, "max_iter"),
    ("eps_abs", float("nan"), "eps_abs"),
    ("direct_handover_speed_mps", -1.0, "direct_handover_speed_mps"),
    ("direct_handover_speed_after_handover_mps", float("nan"), "direct_handover_speed_after_handover"),
])
def test_settings_reject_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        MpcSettings(**{field: value})  # type: ignore[arg-type]


def test_compiled_assembly_matches_a_numpy_reference() -> None:
    """Rows and linear cost of one assembled QP against the formulas written out in NumPy."""
    from benchmarks.solver_timing import benchmark_curvature, hazard_envelope
    from planner.mpc.qp import corridor_over_body

    params = VehicleParams()
    settings = MpcSettings(horizon_steps=12, jit=False)
    qp = MpcQp(params, settings)
    n, lay = 12, qp.layout
    rng = np.random.default_rng(3)
    x_lin = np.column_stack([40.0 + 1.1 * np.arange(n + 1), rng.uniform(-0.5, 0.5, n + 1),
                             rng.uniform(-0.2, 0.2, n + 1), rng.uniform(8, 12, n + 1),
                             rng.uniform(-0.1, 0.1, n + 1)])
    u_lin = rng.uniform(-0.5, 0.5, (n, 2))
    state, previous = x_lin[0].copy(), np.array([0.3, -0.05])
    envelope = hazard_envelope(hazard_s_m=50.0)
    data = qp.update(state, x_lin, u_lin, benchmark_curvature, envelope, 9.0, None, previous)
    lo, hi, vlo, vhi = corridor_over_body(envelope, x_lin[1:, 0], params.rear_overhang_m,
                                          params.body_front_m)
    psi = x_lin[1:, 2]
    lon = np.array([params.body_front_m, -params.rear_overhang_m] * 2)
    side = np.array([-1.0, -1.0, 1.0, 1.0]) * params.half_width_m
    slope = lon * np.cos(psi)[:, None] - side * np.sin(psi)[:, None]
    offset = lon * np.sin(psi)[:, None] + side * np.cos(psi)[:, None] - slope * psi[:, None]
    fp_l = data.lower[lay.row_fp:lay.row_speed].reshape(n, 4)
    fp_u = data.upper[lay.row_fp:lay.row_speed].reshape(n, 4)
    np.testing.assert_allclose(fp_l[:, :2], lo[:, None] - offset[:, :2], atol=1e-12)
    np.testing.assert_allclose(fp_u[:, 2:], hi[:, None] - offset[:, 2:], atol=1e-12)
    assert np.isneginf(fp_l[:, 2:]).all() and np.isposinf(fp_u[:, :2]).all()
    np.testing.assert_allclose(data.lower[lay.row_speed:lay.row_input:2], vlo)
    np.testing.assert_allclose(data.upper[lay.row_speed + 1:lay.row_input:2], vhi)
    dense = data.A.toarray()
    rows = lay.row_fp + 4 * np.arange(n)
    np.testing.assert_allclose(dense[rows, lay.x0 + 5 * (np.arange(n) + 1) + 2], slope[:, 0], atol=1e-12)
    # dynamics rows: x_{k+1} - A_k x_k - B_k u_k = c_k with the model's own Jacobians
    lin = qp.model.linearization_function(settings.dt_s)
    kappa = benchmark_curvature(x_lin[:, 0])
    for k in (0, n - 1):
        x_rel = x_lin[k].copy()
        x_rel[0] -= state[0]
        x_next, a_k, b_k = (np.asarray(m) for m in lin(x_rel, u_lin[k], kappa[k]))
        row = slice(lay.row_dyn + 5 * k, lay.row_dyn + 5 * k + 5)
        np.testing.assert_allclose(-dense[row, lay.x0 + 5 * k:lay.x0 + 5 * k + 5], a_k, atol=1e-12)
        np.testing.assert_allclose(-dense[row, lay.u0 + 2 * k:lay.u0 + 2 * k + 2], b_k, atol=1e-12)
        affine = x_next.ravel() - a_k @ x_rel - b_k @ u_lin[k]
        np.testing.assert_allclose(data.lower[row], affine, atol=1e-10)
    cfg = settings
    qx = data.q[:lay.u0].reshape(n + 1, 5)
    w_reg = cfg.weight_position_regularization
    np.testing.assert_allclose(qx[:, 0], -2 * w_reg * (x_lin[:, 0] - state[0]))
    np.testing.assert_allclose(qx[1:n, 1], -2 * cfg.weight_lateral * qp.lateral_ref[:-1])
    np.testing.assert_allclose(qx[1:n, 3], -2 * cfg.weight_speed * qp.speed_ref[:-1])
    terminal = qp.terminal_weight(float(qp.speed_ref[-1]), float(kappa[-1]))
    ref_n = np.array([qp.lateral_ref[-1], 0.0, qp.speed_ref[-1], 0.0])
    np.testing.assert_allclose(qx[n, 1:], -2 * terminal @ ref_n, atol=1e-10)
    w_change = np.array([cfg.weight_accel_change, cfg.weight_steer_rate_change])
    np.testing.assert_allclose(data.q[lay.u0:lay.u0 + 2], -2 * w_change * previous)
    np.testing.assert_allclose(data.q[lay.el0:], cfg.weight_slack_l1)
    np.testing.assert_allclose(data.lower[:5], np.r_[0.0, state[1:]])


_REFERENCE_QPS: dict[str, MpcQp] = {}


def _reference_qp(rule: LateralReference) -> MpcQp:
    if rule not in _REFERENCE_QPS:  # compiling takes a few seconds: once per rule
        _REFERENCE_QPS[rule] = MpcQp(PARAMS, MpcSettings(horizon_steps=12, lateral_reference=rule))
    return _REFERENCE_QPS[rule]


@st.composite
def long_envelopes(draw: st.DrawFn, infinities: bool = True) -> Envelope:
    count = draw(st.integers(1, 140))
    s = np.cumsum(draw(st.lists(st.floats(0.05, 6.0), min_size=count, max_size=count)))
    bound = (st.one_of(st.floats(-5, 5), st.sampled_from([np.inf, -np.inf])) if infinities
             else st.floats(-5, 5))
    lat_lo, lat_hi, v_lo, v_hi = (np.array(draw(st.lists(bound, min_size=count, max_size=count)))
                                  for _ in range(4))
    return Envelope(s, lat_lo, lat_hi, v_lo, v_hi)


@settings(max_examples=80, deadline=None)
@given(envelope=st.one_of(long_envelopes(), long_envelopes(infinities=False)),
       positions=st.lists(st.floats(-10.0, 400.0), min_size=12, max_size=12),
       rule=st.sampled_from(["centre", "offset"]),
       wanted=st.one_of(st.none(), st.floats(-3.0, 3.0),
                        st.lists(st.floats(-3.0, 3.0), min_size=13, max_size=13)),
       speed=st.floats(0.0, 40.0))
def test_compiled_corridor_and_references_equal_numpy(envelope, positions, rule, wanted, speed) -> None:
    """The compiled look-up gives NumPy's corridor and references, or declines (over its size).

    Half the envelopes are finite, which takes the look-up without the rule for infinities.
    """
    qp = _reference_qp(rule)
    s = np.array(positions)
    lateral = None if wanted is None else np.asarray(wanted, float)
    expected = qp.references(envelope, s, lateral, speed)
    knots = envelope.s_m[None, :]
    inside = ((knots > s[:, None] - PARAMS.rear_overhang_m)
              & (knots < s[:, None] + PARAMS.body_front_m)).sum(axis=1).max()
    if not qp._compiled_references(envelope, s, lateral, speed):
        assert envelope.n_knots > CORRIDOR_KNOTS or inside > STRETCH_KNOTS
        return
    assert inside <= STRETCH_KNOTS
    got = qp._references.reshape(6, 12)
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(expected))
    np.testing.assert_array_equal(got[~np.isfinite(got)], expected[~np.isfinite(expected)])
    np.testing.assert_allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], rtol=0, atol=1e-9)


def test_a_finite_envelope_after_a_longer_one_with_infinities_reads_no_stale_infinity() -> None:
    """The finite look-up past the last knot reads the next slot's value (times 0): the slots an
    earlier, longer envelope filled with infinities must not turn that into NaN."""
    qp = _reference_qp("centre")
    s_long = np.arange(60) * 1.5
    unbounded = np.full(60, np.inf)
    longer = Envelope(s_long, -unbounded, unbounded, np.zeros(60), unbounded)
    positions = np.linspace(5.0, 40.0, 12)
    assert qp._compiled_references(longer, positions, None, 10.0)
    short = Envelope(np.array([0.0, 4.0, 8.0]), np.array([-1.0, -1.2, -0.8]), np.array([1.5, 1.4, 1.6]),
                     np.zeros(3), np.full(3, 12.0))
    assert short.finite
    assert qp._compiled_references(short, positions, None, 10.0)  # most positions past s = 8 m
    got = qp._references.reshape(6, 12)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, qp.references(short, positions, None, 10.0), rtol=0, atol=1e-9)


@pytest.mark.parametrize("infinite", [False, True], ids=["finite", "with-infinities"])
def test_a_stretch_with_more_knots_than_the_table_takes_the_numpy_look_up(infinite: bool) -> None:
    """Knots 0.25 m apart put 18 inside the body's 4.7 m: declined, and the QP gets NumPy's values."""
    qp = _reference_qp("centre")
    s_knots = np.arange(100) * 0.25
    lower = -1.0 - 0.1 * np.sin(s_knots)
    upper = np.where(np.arange(100) == 60, np.inf, lower + 3.0) if infinite else lower + 3.0
    envelope = Envelope(s_knots, lower, upper, np.zeros_like(s_knots), np.full_like(s_knots, 9.0))
    assert envelope.finite is not infinite
    sparse = Envelope(s_knots[::4], lower[::4], upper[::4], np.zeros(25), np.full(25, 9.0))
    positions = np.linspace(3.0, 14.0, 12)
    assert qp._compiled_references(sparse, positions, None, 10.0)  # 4-5 knots a stretch
    assert not qp._compiled_references(envelope, positions, None, 10.0)
    state = np.array([3.0 - 1.0, 0.0, 0.0, 10.0, 0.0])
    x_lin = np.tile(state, (13, 1))
    x_lin[1:, 0] = positions
    qp.update(state, x_lin, np.zeros((12, 2)), 0.0, envelope, 10.0, None, np.zeros(2))
    np.testing.assert_array_equal(qp._references.reshape(6, 12),
                                  qp.references(envelope, positions, None, 10.0))


def test_a_window_over_the_compiled_size_takes_the_numpy_look_up() -> None:
    """Stretches reaching more knots than the compiled function holds: declined, NumPy's values."""
    qp = _reference_qp("centre")
    s_knots = np.arange(CORRIDOR_KNOTS + 40) * 0.5
    lower = -1.0 - 0.1 * np.sin(s_knots)
    envelope = Envelope(s_knots, lower, lower + 3.0, np.zeros_like(s_knots), np.full_like(s_knots, 9.0))
    reach = np.linspace(2.0, s_knots[-1] - 2.0, 12)  # from the first knots to the last
    assert not qp._compiled_references(envelope, reach, None, 10.0)
    near = np.linspace(2.0, 8.0, 12)  # the same envelope, a window of some 25 knots
    assert qp._compiled_references(envelope, near, None, 10.0)
    np.testing.assert_allclose(qp._references.reshape(6, 12), qp.references(envelope, near, None, 10.0),
                               rtol=0, atol=1e-9)


@st.composite
def dense_envelopes(draw: st.DrawFn) -> Envelope:
    """Longer than the compiled look-up takes: up to 600 knots 0.3-1 m apart, some bounds infinite.

    Drawn from a seeded generator: hypothesis' own draws of 600 x 5 numbers make too large an
    example for it to shrink.
    """
    count = draw(st.integers(CORRIDOR_KNOTS + 1, 600))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    s = np.cumsum(rng.uniform(0.3, 1.0, count))
    bounds = rng.uniform(-5.0, 5.0, (4, count))
    bounds[rng.random((4, count)) < 0.05] = np.inf
    bounds[rng.random((4, count)) < 0.05] = -np.inf
    return Envelope(s, *bounds)


@settings(max_examples=40, deadline=None)
@given(envelope=dense_envelopes(), start=st.floats(-20.0, 650.0),
       steps=st.lists(st.floats(0.0, 1.2), min_size=12, max_size=12),
       rule=st.sampled_from(["centre", "offset"]))
def test_a_long_envelope_goes_to_the_compiled_look_up_as_the_window_the_body_reaches(
        envelope, start, steps, rule) -> None:
    qp = _reference_qp(rule)
    s = start + np.cumsum(steps)
    expected = qp.references(envelope, s, None, 10.0)
    assert qp._compiled_references(envelope, s, None, 10.0)  # the stretches span few knots
    got = qp._references.reshape(6, 12)
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(expected))
    np.testing.assert_array_equal(got[~np.isfinite(got)], expected[~np.isfinite(expected)])
    np.testing.assert_allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], rtol=0, atol=1e-9)


def _numpy_is_finite(qp: QpData) -> bool:
    """The test of QpData.is_finite, element by element (the reference)."""
    return bool(np.isfinite(qp.P.data).all() and np.isfinite(qp.q).all()
                and np.isfinite(qp.A.data).all() and not np.isnan(qp.lower).any()
                and not np.isnan(qp.upper).any())


@pytest.mark.parametrize("jit", [False, True])
@pytest.mark.parametrize(("case", "fit"), [
    ("calm", True), ("nan curvature", False), ("on the centre of curvature", False),
    ("nan linearisation speed", False), ("nan in the bounds only", False),
    ("nan terminal weight", False)])
def test_the_builders_finite_flag_matches_an_element_wise_check(jit: bool, case: str, fit: bool
                                                                ) -> None:
    """The assembly's own flag, the fallback check of a QP without one, and NumPy agree."""
    builder = MpcQp(PARAMS, MpcSettings(horizon_steps=8, jit=jit))
    n = builder.N
    state = np.array([0.0, 0.5, 0.0, 8.0, 0.0])
    x_lin = np.tile(state, (n + 1, 1))
    x_lin[:, 0] = 0.8 * np.arange(n + 1)
    curvature: float = 0.0
    if case == "nan curvature":
        curvature = float("nan")
    elif case == "on the centre of curvature":
        curvature = 2.0  # 1 - kappa d = 0 at d = 0.5 m
    elif case == "nan linearisation speed":
        x_lin[4, 3] = np.nan
    elif case == "nan in the bounds only":
        # A NaN lower corridor bound at one knot (no envelope holds one): it reaches two corner
        # rows' lower bounds and nothing else, as the lateral reference is not taken from it.
        numpy_references = builder.references

        def references(envelope: Envelope, s_m: np.ndarray, lateral_ref_m: float | np.ndarray | None,
                       speed_ref_mps: float) -> np.ndarray:
            rows = numpy_references(envelope, s_m, lateral_ref_m, speed_ref_mps)
            rows[0, 3] = np.nan
            return rows

        builder._compiled_references = lambda *args: False  # type: ignore[method-assign]
        builder.references = references  # type: ignore[method-assign]
    elif case == "nan terminal weight":
        builder._cached_terminal_weight = lambda key: np.full((4, 4), np.nan)  # type: ignore[method-assign]
    lane = Envelope.constant(-10.0, 100.0, -1.75, 1.75, 0.0, 15.0)
    qp = builder.update(state, x_lin, np.zeros((n, 2)), curvature, lane, 8.0, None,
                        np.zeros(2))
    if case == "nan in the bounds only":
        assert np.isfinite(qp.q).all() and np.isfinite(qp.A.data).all()
    assert qp.finite is fit
    assert _numpy_is_finite(qp) is fit
    assert replace(qp, finite=None).is_finite() is fit
    if case == "nan terminal weight":
        # a new terminal weight makes the Hessian finite again, and the flag follows
        del builder._cached_terminal_weight
        again = builder.update(state, x_lin, np.zeros((n, 2)), curvature, lane, 3.0, None,
                               np.zeros(2))
        assert again.P_changed and again.finite and _numpy_is_finite(again)


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "interpreted"])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), band=st.tuples(st.floats(0.0, 12.0), st.floats(0.0, 12.0)))
def test_speed_rows_violation_is_the_speed_rows_measure_at_knots_1_to_n_minus_1(jit, seed, band) -> None:
    """The compiled measure equals ``max(v - e - upper, lower - v - e)`` over knots 1..N-1 in NumPy,
    with the band the last update wrote, whatever happens at knot N."""
    qp = _speed_check_qp(jit)
    n, lay = qp.N, qp.layout
    rng = np.random.default_rng(seed)
    x = np.zeros((n + 1, 5))
    x[:, 3] = rng.uniform(0.0, 15.0, n + 1)
    x[:, 0] = np.cumsum(x[:, 3]) * 0.1
    low, high = min(band), max(band)
    envelope = Envelope(np.array([0.0, 40.0, 400.0]), np.array([-2.0, -1.0, -2.0]), np.array([2.0, 2.0, 2.0]),
                        np.array([low, 0.5 * low, low]), np.array([high, high + 1.0, high]))
    qp.update(x[0], x, np.zeros((n, 2)), 0.0, envelope, 10.0, None, np.zeros(2))
    z = rng.normal(0.0, 3.0, lay.n_variables)
    z[lay.ev0 + n - 1] = rng.choice([-1e6, 1e6])  # knot N's slack: never read
    speeds, slack = lay.states(z)[1:-1, 3], lay.speed_slack(z)[:-1]
    vlo, vhi = qp.corridor[2][:-1], qp.corridor[3][:-1]
    expected = max(float((speeds - slack - vhi).max()), float((vlo - speeds - slack).max()))
    assert qp.speed_rows_violation(z) == pytest.approx(expected, abs=1e-12, rel=0.0)
    with pytest.raises(InvalidInputError, match="z must have shape"):
        qp.speed_rows_violation(z[:-1])


_SPEED_CHECK_QPS: dict[bool, MpcQp] = {}


def _speed_check_qp(jit: bool) -> MpcQp:
    if jit not in _SPEED_CHECK_QPS:
        _SPEED_CHECK_QPS[jit] = MpcQp(PARAMS, MpcSettings(horizon_steps=8, jit=jit))
    return _SPEED_CHECK_QPS[jit]


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 300))
def test_the_assembly_input_blocks_tile_the_vector_in_order(horizon: int) -> None:
    layout = AssemblyInput(horizon)
    stops = [0]
    for name, size in layout.blocks:
        assert layout.slices[name] == slice(stops[-1], stops[-1] + size)
        stops.append(stops[-1] + size)
    assert stops[-1] == layout.size == (5 * (horizon + 1) + 2 * horizon + horizon + 5 + 6 * horizon + 2 + 16
                                        + 2 * horizon)
    assert layout.span("lateral_lower", "speed_reference") == slice(
        layout.slices["lateral_lower"].start, layout.slices["speed_reference"].stop)


def test_the_assembly_input_layout_is_what_the_compiled_assembly_reads() -> None:
    """Blocks written through ``view`` come out of ``split`` (the assembly's side) unchanged."""
    qp = MpcQp(PARAMS, MpcSettings(horizon_steps=4, jit=False))
    layout = qp.inputs
    assert layout.size == qp._assembly.size1_in(0)
    w = np.zeros(layout.size)
    for index, (name, _) in enumerate(layout.blocks):
        layout.view(w, name)[:] = index + 1.0
    symbol = ca.MX.sym("w", layout.size)
    parts = layout.split(symbol)
    read = ca.Function("read", [symbol], [parts[name] for name, _ in layout.blocks])(w)
    for index, ((name, size), block) in enumerate(zip(layout.blocks, read, strict=True)):
        np.testing.assert_array_equal(np.asarray(block).ravel(), np.full(size, index + 1.0), err_msg=name)


@pytest.mark.parametrize("horizon", [1, 2.0, True])
def test_the_assembly_input_layout_refuses_a_bad_horizon(horizon: object) -> None:
    with pytest.raises(InvalidInputError, match=r"horizon_steps must be an integer of at least 2, got"):
        AssemblyInput(horizon)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="comes after"):
        AssemblyInput(3).span("terminal", "states")
