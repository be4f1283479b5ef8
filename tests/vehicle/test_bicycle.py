"""The kinematic bicycle against independent references."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from preempt_base import InvalidInputError
from vehicle import KinematicBicycle, VehicleParams

PARAMS = VehicleParams.midsize_sedan()


def _rollout(model, x0, u, dt, steps, curvature=0.0, method="rk4"):
    x = np.asarray(x0, float)
    out = [x]
    for _ in range(steps):
        x = model.step(x, u, dt, curvature, method)
        out.append(x)
    return np.asarray(out)


@pytest.mark.parametrize("steer", [0.05, 0.2, -0.3, 0.55])
def test_constant_steering_drives_circle_of_rear_axle_radius(steer):
    model = KinematicBicycle(PARAMS)
    radius = PARAMS.wheelbase_m / math.tan(abs(steer))
    assert model.turning_radius_m(steer) == pytest.approx(radius, rel=1e-15)
    states = _rollout(model, [0, 0, 0, 8.0, steer], np.zeros(2), 1e-3, 4000)
    centre = np.array([0.0, math.copysign(radius, steer)])
    distance = np.hypot(states[:, 0] - centre[0], states[:, 1] - centre[1])
    np.testing.assert_allclose(distance, radius, rtol=1e-6)
    # Heading advances at v / R, the arc length at v t.
    np.testing.assert_allclose(states[-1, 2], math.copysign(8.0 * 4.0 / radius, steer), rtol=1e-9)


def test_zero_steering_goes_straight_along_heading():
    model = KinematicBicycle(PARAMS)
    heading = 0.7
    states = _rollout(model, [1.0, 2.0, heading, 5.0, 0.0], np.array([1.0, 0.0]), 0.05, 100)
    t = 5.0
    travelled = 5.0 * t + 0.5 * t**2
    np.testing.assert_allclose(states[-1, :2], [1 + travelled * math.cos(heading),
                                                2 + travelled * math.sin(heading)], rtol=1e-12)
    np.testing.assert_allclose(states[:, 2], heading, atol=0)


def _reference_solution(model, x0, u, t_end, curvature=0.0):
    sol = solve_ivp(lambda t, x: model.derivative(x, u, curvature), (0, t_end), x0,
                    method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1]


@pytest.mark.parametrize(("method", "order"), [("rk4", 4), ("euler", 1)])
def test_integrator_error_shrinks_with_its_order(method, order):
    model = KinematicBicycle(PARAMS)
    x0 = np.array([0.0, 0.0, 0.2, 10.0, 0.1])
    u = np.array([0.8, 0.15])
    t_end = 2.0
    exact = _reference_solution(model, x0, u, t_end)
    errors = []
    for steps in (20, 40, 80):
        x_end = _rollout(model, x0, u, t_end / steps, steps, method=method)[-1]
        errors.append(np.linalg.norm(x_end - exact))
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(observed, order, atol=0.25)


@pytest.mark.parametrize("frame", ["cartesian", "frenet"])
@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_casadi_jacobians_match_central_differences(frame, method):
    model = KinematicBicycle(PARAMS, frame)
    lin = model.linearization_function(0.1, method)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = np.array([5.0, 0.4, 0.1, 9.0, 0.05]) + 0.1 * rng.standard_normal(5)
        u = rng.standard_normal(2) * [1.0, 0.1]
        kappa = 0.02
        x_next, A, B = (np.asarray(v) for v in lin(x, u, kappa))
        np.testing.assert_allclose(x_next.ravel(), model.step(x, u, 0.1, kappa, method), atol=1e-12)
        h = 1e-6
        A_fd = np.column_stack([
            (model.step(x + h * e, u, 0.1, kappa, method) - model.step(x - h * e, u, 0.1, kappa, method))
            / (2 * h) for e in np.eye(5)])
        B_fd = np.column_stack([
            (model.step(x, u + h * e, 0.1, kappa, method) - model.step(x, u - h * e, 0.1, kappa, method))
            / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(A, A_fd, atol=1e-6)
        np.testing.assert_allclose(B, B_fd, atol=1e-6)


finite = st.floats(-3.0, 3.0, allow_nan=False)


@given(
    x=st.tuples(st.floats(-50, 50), st.floats(-2, 2), st.floats(-1, 1), st.floats(0, 30),
                st.floats(-0.6, 0.6)),
    u=st.tuples(finite, st.floats(-0.5, 0.5)),
    kappa=st.floats(-0.05, 0.05),
    frame=st.sampled_from(["cartesian", "frenet"]),
)
def test_casadi_and_numpy_versions_agree(x, u, kappa, frame):
    model = KinematicBicycle(PARAMS, frame)
    x, u = np.array(x), np.array(u)
    f = model.continuous_function()
    np.testing.assert_allclose(np.asarray(f(x, u, kappa)).ravel(), model.derivative(x, u, kappa),
                               rtol=1e-12, atol=1e-12)
    step = model.discrete_function(0.1)
    np.testing.assert_allclose(np.asarray(step(x, u, kappa)).ravel(), model.step(x, u, 0.1, kappa),
                               rtol=1e-12, atol=1e-12)


def test_casadi_expression_accepts_mx():
    model = KinematicBicycle(PARAMS, "frenet")
    x, u, k = ca.MX.sym("x", 5), ca.MX.sym("u", 2), ca.MX.sym("k")
    f = ca.Function("f", [x, u, k], [model.derivative_casadi(x, u, k)])
    xv, uv = np.array([0, 0.3, 0.1, 7, 0.05]), np.array([0.2, 0.01])
    np.testing.assert_allclose(np.asarray(f(xv, uv, 0.01)).ravel(), model.derivative(xv, uv, 0.01),
                               rtol=1e-14)


@given(x=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3), st.floats(0, 20),
                   st.floats(-0.5, 0.5)),
       u=st.tuples(st.floats(-3, 3), st.floats(-0.5, 0.5)))
def test_mirror_symmetry(x, u):
    """Mirroring the world about the x axis mirrors y, heading, steering and steering rate."""
    model = KinematicBicycle(PARAMS)
    mirror = np.array([1, -1, -1, 1, -1.0])
    x, u = np.array(x), np.array(u)
    a = model.step(x, u, 0.1)
    b = model.step(mirror * x, np.array([1, -1.0]) * u, 0.1)
    np.testing.assert_allclose(mirror * a, b, rtol=1e-12, atol=1e-12)


def test_batched_derivative_matches_columns():
    model = KinematicBicycle(PARAMS, "frenet")
    rng = np.random.default_rng(0)
    X = rng.standard_normal((5, 7))
    U = rng.standard_normal((2, 7))
    batched = model.derivative(X, U, 0.01)
    for j in range(7):
        np.testing.assert_allclose(batched[:, j], model.derivative(X[:, j], U[:, j], 0.01))


class _Clothoid:
    """A reference path with curvature k0 + k1 s, integrated finely (independent of the model)."""

    def __init__(self, k0: float, k1: float, length: float):
        self.k0, self.k1 = k0, k1
        s = np.linspace(0, length, 20001)
        heading = k0 * s + 0.5 * k1 * s**2
        sol = solve_ivp(lambda t, p: [math.cos(k0 * t + 0.5 * k1 * t * t),
                                      math.sin(k0 * t + 0.5 * k1 * t * t)],
                        (0, length), [0.0, 0.0], t_eval=s, rtol=1e-12, atol=1e-12)
        self.s, self.heading, self.x, self.y = s, heading, sol.y[0], sol.y[1]

    def curvature(self, s):
        return self.k0 + self.k1 * s

    def to_cartesian(self, s, d, heading_error):
        theta = self.k0 * s + 0.5 * self.k1 * s**2
        px, py = np.interp(s, self.s, self.x), np.interp(s, self.s, self.y)
        return px - d * math.sin(theta), py + d * math.cos(theta), theta + heading_error


@pytest.mark.parametrize(("k0", "k1"), [(0.02, 0.0), (0.0, 4e-4), (-0.01, 3e-4)])
def test_cartesian_and_frenet_forms_agree_on_curved_path(k0, k1):
    path = _Clothoid(k0, k1, 120.0)
    frenet = KinematicBicycle(PARAMS, "frenet")
    cart = KinematicBicycle(PARAMS, "cartesian")
    xf = np.array([2.0, 0.5, 0.05, 10.0, 0.0])
    px, py, heading = path.to_cartesian(xf[0], xf[1], xf[2])
    xc = np.array([px, py, heading, xf[3], xf[4]])
    u = np.array([0.3, 0.02])
    for _ in range(60):
        xf = frenet.step(xf, u, 0.05, path.curvature)
        xc = cart.step(xc, u, 0.05)
    px, py, heading = path.to_cartesian(xf[0], xf[1], xf[2])
    np.testing.assert_allclose([px, py], xc[:2], atol=2e-4)
    assert heading == pytest.approx(xc[2], abs=1e-6)
    np.testing.assert_allclose(xf[3:], xc[3:], atol=1e-12)


# Bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_state_is_rejected(bad):
    model = KinematicBicycle(PARAMS)
    with pytest.raises(InvalidInputError, match=r"state must be finite"):
        model.step(np.array([0, bad, 0, 1, 0.0]), np.zeros(2), 0.1)
    with pytest.raises(InvalidInputError, match=r"control must be finite"):
        model.step(np.zeros(5), np.array([bad, 0.0]), 0.1)


@pytest.mark.parametrize("dt", [0.0, -0.1, np.nan])
def test_non_positive_dt_is_rejected(dt):
    model = KinematicBicycle(PARAMS)
    with pytest.raises(InvalidInputError, match=r"dt_s must"):
        model.step(np.zeros(5), np.zeros(2), dt)
    with pytest.raises(InvalidInputError, match=r"dt_s must"):
        model.linearization_function(dt)


def test_wrong_shape_and_names_are_rejected():
    model = KinematicBicycle(PARAMS)
    with pytest.raises(InvalidInputError, match=r"5 rows"):
        model.step(np.zeros(4), np.zeros(2), 0.1)
    with pytest.raises(InvalidInputError, match=r"frame must be one of"):
        KinematicBicycle(PARAMS, "polar")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match=r"method must be one of"):
        model.step(np.zeros(5), np.zeros(2), 0.1, method="rk45")  # type: ignore[arg-type]
