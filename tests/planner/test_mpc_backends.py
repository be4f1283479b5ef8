"""Every QP backend solves the same QP to the same answer; warm starting saves iterations."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.solver_timing import benchmark_curvature, hazard_envelope
from constraints import Envelope
from planner import MpcController, MpcSettings, available_backends
from planner.mpc import BACKENDS, PiqpBackend, QpData, exact_qp_solution, make_backend
from preempt_base import InvalidInputError
from tests.conftest import require_extra
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

PARAMS = VehicleParams()
N = 25
NX_STATES = 5 * (N + 1)  # the state block of a decision vector


@pytest.fixture(scope="module")
def manoeuvre_qp() -> QpData:
    """The QP of a cycle in the middle of the passing manoeuvre (envelope constraints active)."""
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=N))
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([40.0, 0.0, 0.0, 10.0, 0.0]),
                  PlantSettings(dt_s=0.1), benchmark_curvature)
    envelope = hazard_envelope()
    for _ in range(25):
        plan = mpc.solve(plant.state.copy(), envelope, benchmark_curvature, 12.0)
        plant.step(plan.first_input)
    qp = mpc.qp
    return QpData(P=qp.P.copy(), q=qp.q.copy(), A=qp.A.copy(), lower=qp.l.copy(), upper=qp.u.copy(),
                  P_changed=True)


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
@pytest.mark.parametrize("backend", available_backends())
def test_every_backend_gives_the_same_qp_solution(backend: str, manoeuvre_qp: QpData) -> None:
    reference = exact_qp_solution(manoeuvre_qp, "piqp")
    assert reference.status == "solved" and reference.x is not None
    settings = MpcSettings(horizon_steps=N, backend=backend, eps_abs=1e-6, eps_rel=1e-6, polishing=True)
    solution = make_backend(backend, settings, manoeuvre_qp).solve(manoeuvre_qp)
    assert solution.status == "solved" and solution.x is not None
    # 2e-4: OSQP at eps 1e-3 with polishing; the setup-every-cycle variant has no tighter
    # re-solve when polishing fails.
    np.testing.assert_allclose(solution.x, reference.x, atol=2e-4)
    # the manoeuvre is real: some corridor bound is active in the reference solution
    row = manoeuvre_qp.A @ reference.x
    active = np.isclose(row, manoeuvre_qp.lower, atol=1e-6) & ~np.isclose(
        manoeuvre_qp.lower, manoeuvre_qp.upper)
    assert active.any()


def test_piqp_and_clarabel_agree_at_tight_tolerance(manoeuvre_qp: QpData) -> None:
    """Two independent interior-point solvers as each other's reference."""
    a = exact_qp_solution(manoeuvre_qp, "piqp")
    b = exact_qp_solution(manoeuvre_qp, "clarabel")
    assert a.x is not None and b.x is not None
    np.testing.assert_allclose(a.x, b.x, atol=1e-5)


def _closed_loop_effort(backend: str, warm: bool) -> tuple[list[int], list[float]]:
    mpc = MpcController(PARAMS, MpcSettings(horizon_steps=N, backend=backend, warm_start=warm))
    plant = Plant(KinematicBicycle(PARAMS, "frenet"), np.array([30.0, 0.0, 0.0, 10.0, 0.0]),
                  PlantSettings(dt_s=0.1), benchmark_curvature)
    envelope = hazard_envelope()
    iterations, times = [], []
    for _ in range(40):
        plan = mpc.solve(plant.state.copy(), envelope, benchmark_curvature, 12.0)
        assert plan.status == "solved"
        iterations.append(plan.iterations)
        times.append(plan.solve_time_s)
        plant.step(plan.first_input)
    return iterations, times


@pytest.mark.parametrize("backend", [name for name in available_backends()
                                     if BACKENDS[name.partition(":")[0]].supports_warm_start])
def test_warm_start_lowers_the_iteration_count(backend: str) -> None:
    warm_iterations, warm_times = _closed_loop_effort(backend, warm=True)
    cold_iterations, cold_times = _closed_loop_effort(backend, warm=False)
    if min(warm_iterations) >= 0 and min(cold_iterations) >= 0:
        assert np.mean(warm_iterations[1:]) < 0.7 * np.mean(cold_iterations[1:])
    else:
        # CasADi's OSQP plugin reports no iteration count: compare the solver's time instead
        assert np.median(warm_times[1:]) < np.median(cold_times[1:])


def test_unknown_qpsolvers_solver_is_rejected(manoeuvre_qp: QpData) -> None:
    with pytest.raises(InvalidInputError, match="not installed"):
        make_backend("qpsolvers:nosuchsolver", MpcSettings(horizon_steps=N), manoeuvre_qp)
    with pytest.raises(InvalidInputError, match="unknown QP backend"):
        make_backend("qpsolvers", MpcSettings(horizon_steps=N), manoeuvre_qp)


def test_a_backend_is_one_registered_class(manoeuvre_qp: QpData) -> None:
    """Registering a class is all it takes: names, construction and the controller see it."""
    from planner.mpc import OsqpBackend, QpBackend, QpSolution, register_backend

    @register_backend("test-delegate")
    class Delegate(QpBackend):
        supports_warm_start = True

        def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
            super().__init__(settings, qp, option)
            self.inner = OsqpBackend(settings, qp)

        def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
                  ) -> QpSolution:
            return self.inner.solve(qp, x0, y0)

    try:
        assert "test-delegate" in available_backends() and BACKENDS["test-delegate"] is Delegate
        mpc = MpcController(PARAMS, MpcSettings(horizon_steps=N, backend="test-delegate", jit=False))
        plan = mpc.solve(np.array([0.0, 0.0, 0.0, 10.0, 0.0]), Envelope.unbounded(0.0, 300.0), 0.0, 10.0)
        assert plan.status.usable and plan.backend == "test-delegate"
        with pytest.raises(InvalidInputError, match="already registered"):
            register_backend("test-delegate")(Delegate)
    finally:
        BACKENDS.remove("test-delegate")
    with pytest.raises(InvalidInputError, match="unknown QP backend"):
        MpcController(PARAMS, MpcSettings(horizon_steps=N, backend="test-delegate"))


@pytest.mark.parametrize(("status", "usable"), [("solved", True), ("solved-inaccurate", True),
                                                ("max-iterations", False), ("solver-error", False)])
def test_solver_status_is_one_readable_enum(status: str, usable: bool) -> None:
    from planner.mpc import SolverStatus

    value = SolverStatus(status)
    assert value.usable is usable and value == status and f"{value}" == status


@require_extra("piqp", "clarabel")
def test_piqp_takes_the_tightest_of_several_bound_rows_on_a_variable(manoeuvre_qp: QpData) -> None:
    """A variable with two unit rows (not the MPC's layout) is held to the tighter of them."""
    import scipy.sparse as sp

    free = exact_qp_solution(manoeuvre_qp, "clarabel").x
    assert free is not None
    column = int(np.argmax(np.abs(free)))
    unit = sp.csc_matrix(([1.0, 1.0], ([0, 1], [column, column])),
                         shape=(2, manoeuvre_qp.A.shape[1]))
    tight = abs(free[column]) - 0.05  # the second row cuts into the free solution
    qp = QpData(P=manoeuvre_qp.P, q=manoeuvre_qp.q, A=sp.vstack([manoeuvre_qp.A, unit]).tocsc(),
                lower=np.concatenate([manoeuvre_qp.lower, [-tight, -1e3]]),
                upper=np.concatenate([manoeuvre_qp.upper, [tight, 1e3]]), P_changed=True)
    exact = exact_qp_solution(qp, "clarabel")
    assert exact.x is not None
    solution = make_backend("piqp", MpcSettings(horizon_steps=N, backend="piqp"), qp).solve(qp)
    assert solution.status == "solved" and solution.x is not None
    assert abs(solution.x[column]) == pytest.approx(tight, abs=1e-6)
    np.testing.assert_allclose(solution.x, exact.x, atol=1e-5)


@require_extra("piqp", "clarabel")
@pytest.mark.parametrize(("eps_abs", "eps_rel", "within_m"), [(1e-8, 1e-9, 1e-5), (1e-6, 1e-7, 1e-3)])
def test_piqp_stops_at_the_tolerances_it_is_given(manoeuvre_qp: QpData, eps_abs: float,
                                                  eps_rel: float, within_m: float) -> None:
    """The tolerances reach PIQP's residual and duality-gap tests; the looser ones the planner
    uses take fewer iterations and stay within a millimetre of an exact solve."""
    settings = MpcSettings(horizon_steps=N, backend="piqp", piqp_eps_abs=eps_abs, piqp_eps_rel=eps_rel)
    backend = make_backend("piqp", settings, manoeuvre_qp)
    assert isinstance(backend, PiqpBackend)
    chosen = backend._solver.settings
    assert (chosen.eps_abs, chosen.eps_duality_gap_abs) == (eps_abs, eps_abs)
    assert (chosen.eps_rel, chosen.eps_duality_gap_rel) == (eps_rel, eps_rel)
    solution = backend.solve(manoeuvre_qp)
    exact = exact_qp_solution(manoeuvre_qp, "clarabel")
    assert solution.status == "solved" and solution.x is not None and exact.x is not None
    np.testing.assert_allclose(solution.x[:NX_STATES], exact.x[:NX_STATES], atol=within_m)
    tight = make_backend("piqp", MpcSettings(horizon_steps=N, backend="piqp"), manoeuvre_qp)
    assert solution.iterations <= tight.solve(manoeuvre_qp).iterations


@pytest.mark.parametrize(("field", "value"), [("piqp_eps_abs", 0.0), ("piqp_eps_abs", 2.0),
                                              ("piqp_eps_rel", -1e-9), ("piqp_eps_rel", float("nan"))])
def test_piqp_tolerances_are_checked(field: str, value: float) -> None:
    with pytest.raises(InvalidInputError, match=field):
        MpcSettings(**{field: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("weight", [0.0, -1.0, float("nan"), 1e4])
def test_osqp_corner_row_weight_is_checked(weight: float) -> None:
    with pytest.raises(InvalidInputError, match="osqp_corner_row_weight"):
        MpcSettings(osqp_corner_row_weight=weight)


def test_the_planner_uses_the_realtime_preset_and_only_the_hybrid_backend_hands_over():
    from planner import PlannerSettings
    from planner.mpc import BACKENDS, MpcSettings

    assert PlannerSettings().mpc == MpcSettings.realtime()
    assert MpcSettings.realtime() != MpcSettings()
    assert [name for name, cls in BACKENDS.items() if cls.hands_over] == ["osqp-piqp"]
