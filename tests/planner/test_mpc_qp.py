"""The MPC's QP pieces against independent references: Jacobians, corridor look-up, LQR, layout."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from common import InvalidInputError
from constraints import Envelope
from planner.mpc import MpcQp, MpcSettings, QpLayout, corridor_over_body
from planner.mpc.qp import bounds_at
from vehicle import VehicleParams

PARAMS = VehicleParams()


def test_fused_linearization_matches_finite_differences_of_the_model() -> None:
    """A_k, B_k, c_k from the fused function reproduce central differences of the RK4 step."""
    n = 3
    qp = MpcQp(PARAMS, MpcSettings(horizon_steps=n, jit=False))
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(0, 10, n + 1), rng.normal(0, 0.5, n + 1),
                              rng.normal(0, 0.2, n + 1), rng.uniform(3, 15, n + 1),
                              rng.normal(0, 0.1, n + 1)])
    inputs = rng.normal(0, 1, (n, 2))
    kappa = 0.01
    qp._w_in[:5 * (n + 1)] = states.ravel()
    qp._w_in[5 * (n + 1):5 * (n + 1) + 2 * n] = inputs.ravel()
    qp._w_in[5 * (n + 1) + 2 * n:] = kappa
    qp._evaluate()
    out = qp._w_out
    a_all = out[:25 * n].reshape(n, 5, 5).transpose(0, 2, 1)
    b_all = out[25 * n:35 * n].reshape(n, 2, 5).transpose(0, 2, 1)
    affine = out[35 * n:].reshape(n, 5)
    h = 1e-6
    for k in range(n):
        x, u = states[k], inputs[k]
        step = lambda xx, uu: qp.model.step(xx, uu, 0.1, kappa)  # noqa: E731
        a_fd = np.column_stack([(step(x + h * e, u) - step(x - h * e, u)) / (2 * h) for e in np.eye(5)])
        b_fd = np.column_stack([(step(x, u + h * e) - step(x, u - h * e)) / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(a_all[k], a_fd, atol=1e-6)
        np.testing.assert_allclose(b_all[k], b_fd, atol=1e-6)
        np.testing.assert_allclose(a_all[k] @ x + b_all[k] @ u + affine[k], step(x, u), atol=1e-12)


@st.composite
def envelopes(draw: st.DrawFn) -> Envelope:
    count = draw(st.integers(1, 12))
    s = np.cumsum(draw(st.lists(st.floats(0.2, 8.0), min_size=count, max_size=count)))
    bound = st.one_of(st.floats(-5, 5), st.sampled_from([np.inf, -np.inf]))
    arrays = [np.array(draw(st.lists(bound, min_size=count, max_size=count))) for _ in range(4)]
    return Envelope(s, *arrays)


@settings(max_examples=60, deadline=None)
@given(envelopes(), st.lists(st.floats(-10.0, 80.0), min_size=1, max_size=8))
def test_bounds_and_corridor_match_dense_sampling(envelope: Envelope, positions: list[float]) -> None:
    """One-search interpolation equals Envelope.at; the body-span extremes equal dense sampling."""
    s = np.array(positions)
    np.testing.assert_allclose(bounds_at(envelope, s), np.array(envelope.at(s)), atol=1e-9)
    rear, front = 0.95, 3.75
    got = corridor_over_body(envelope, s, rear, front)
    for j, x in enumerate(s):
        knots = envelope.s_m[(envelope.s_m > x - rear) & (envelope.s_m < x + front)]
        grid = np.concatenate([np.linspace(x - rear, x + front, 401), knots])
        lo, hi, vlo, vhi = envelope.at(grid)
        for value, expected in zip((got[0][j], got[1][j], got[2][j], got[3][j]),
                                   (lo.max(), hi.min(), vlo.max(), vhi.min()), strict=True):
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
])
def test_settings_reject_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        MpcSettings(**{field: value})
