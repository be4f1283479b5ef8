"""The IPOPT nonlinear MPC reference and the solver-timing benchmark's library functions."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from benchmarks.solver_timing import (
    NMPC_VARIANT,
    benchmark_curvature,
    format_solver_timing,
    hazard_envelope,
    time_variant,
    time_variants,
    write_solver_timing_csv,
    write_solver_timing_plot,
)
from planner.mpc import MpcController, MpcSettings, NonlinearMpc
from planner.mpc.backends import exact_qp_solution
from planner.mpc.qp import QpData
from preempt_base import InvalidInputError
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams


def test_hazard_envelope_narrows_beside_the_hazard() -> None:
    envelope = hazard_envelope(hazard_s_m=80.0, hazard_length_m=9.0, hazard_left_edge_m=-0.6,
                               clearance_m=0.5)
    lo, hi, _, vhi = envelope.at(np.array([20.0, 80.0, 150.0]))
    np.testing.assert_allclose(lo, [-1.75, -0.1, -1.75])
    np.testing.assert_allclose(hi, [1.75, 5.25, 1.75])
    assert vhi[1] == pytest.approx(8.0) and envelope.is_valid()


def test_qp_closed_loop_cost_is_close_to_the_nonlinear_mpc() -> None:
    """Same cost, constraints and look-ups: the RTI QP's closed loop is within 1 % of IPOPT's."""
    qp = time_variant("osqp", 20, steps=70, reference_solver="piqp", settle_s=0.0)
    nmpc = time_variant(NMPC_VARIANT, 20, steps=70, settle_s=0.0)
    assert qp.fallbacks == 0 and nmpc.fallbacks == 0
    assert qp.closed_loop_cost == pytest.approx(nmpc.closed_loop_cost, rel=0.01)
    assert qp.max_violation_cm <= 1.0 and nmpc.max_violation_cm <= 1.0
    assert qp.max_exact_distance_cm <= 1.0
    assert math.isnan(nmpc.max_exact_distance_cm)
    assert nmpc.iterations_median > 0


def test_nonlinear_mpc_plans_have_the_plan_shape() -> None:
    nmpc = NonlinearMpc(VehicleParams(), MpcSettings(horizon_steps=10))
    plan = nmpc.solve(np.array([0.0, 0.0, 0.0, 8.0, 0.0]), hazard_envelope(), 0.0, 10.0)
    assert plan.status == "solved" and not plan.fallback
    assert plan.states.shape == (11, 5) and plan.inputs.shape == (10, 2)


def test_benchmark_outputs(tmp_path) -> None:
    rows = [time_variant(name, 10, steps=5, reference_solver=None, settle_s=0.0)
            for name in ("osqp", "osqp-setup-every-cycle")]
    text = format_solver_timing(rows)
    assert "osqp-setup-every-cycle" in text
    path = write_solver_timing_csv(rows, tmp_path / "timing.csv")
    with path.open() as handle:
        read = list(csv.DictReader(handle))
    assert [r["variant"] for r in read] == ["osqp", "osqp-setup-every-cycle"]
    assert float(read[0]["cycle_median_ms"]) > 0.0
    png = write_solver_timing_plot(rows, tmp_path / "timing.png")
    assert png.stat().st_size > 1000


def test_time_variant_rejects_no_steps() -> None:
    with pytest.raises(InvalidInputError, match="steps"):
        time_variant("osqp", 10, steps=0)


def test_do_mpc_runs_the_same_problem_at_the_same_closed_loop_cost() -> None:
    pytest.importorskip("do_mpc", reason="do-mpc is in the 'bench' extra")
    import warnings

    from benchmarks.solver_timing import DOMPC_VARIANT, time_variants

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        qp, dompc = time_variants(["osqp", DOMPC_VARIANT], 20, steps=60, reference_solver=None,
                                  settle_s=0.0)
    assert dompc.fallbacks == 0 and qp.fallbacks == 0
    assert dompc.closed_loop_cost == pytest.approx(qp.closed_loop_cost, rel=0.02)
    assert dompc.overhead >= 1.0


def test_hard_qp_workload_on_the_fixture() -> None:
    from pathlib import Path

    from benchmarks.solver_timing import format_hard_qp_timing, read_qp_set, run_hard_qp_timing

    fixture = Path(__file__).parents[1] / "planner" / "data" / "hard_qps.npz"
    qps = read_qp_set(fixture)[:2]
    rows = run_hard_qp_timing(qps, ("osqp-piqp", "piqp"), repeats=1)
    assert [r.variant for r in rows] == ["osqp-piqp", "piqp"]
    assert all(r.failures == 0 and r.max_exact_distance_cm <= 1.0 for r in rows)
    text = format_hard_qp_timing(rows, 200)
    assert "osqp-piqp" in text and "cap 200" in text
    with pytest.raises(InvalidInputError, match="repeats"):
        run_hard_qp_timing(qps, ("piqp",), repeats=0)


def test_blocks_of_cycles_run_the_same_closed_loops_as_lockstep() -> None:
    """Interleaving changes when a variant's cycles run, never what they compute."""
    def figures(block: int) -> list[tuple[float, ...]]:
        rows = time_variants(["osqp", "piqp"], 12, steps=14, reference_solver="piqp", settle_s=0.0,
                             block_cycles=block)
        return [(r.closed_loop_cost, r.iterations_median, r.iterations_max, r.max_violation_cm,
                 r.max_exact_distance_cm, r.fallbacks) for r in rows]

    lockstep = figures(1)
    assert figures(5) == lockstep  # 14 cycles: blocks of 5, 5 and 4
    assert figures(100) == lockstep  # one block each: the variants one after the other
    with pytest.raises(InvalidInputError, match="block_cycles"):
        time_variants(["osqp"], 12, steps=4, settle_s=0.0, block_cycles=0)


def test_the_exact_check_after_the_loop_is_the_check_after_each_cycle() -> None:
    """The distance to the exact QP solution, kept for after the timed loop, as if taken inline."""
    horizon, steps = 12, 15
    row = time_variant("osqp", horizon, steps=steps, reference_solver="piqp", settle_s=0.0)
    # The benchmark's closed loop by hand, the exact solve right after each cycle.
    params = VehicleParams()
    controller = MpcController(params, MpcSettings(horizon_steps=horizon, backend="osqp"))
    plant = Plant(KinematicBicycle(params, "frenet"), np.array([0.0, 0.0, 0.0, 10.0, 0.0]),
                  PlantSettings(dt_s=controller.settings.dt_s, substeps=4), benchmark_curvature)
    envelope, largest = hazard_envelope(cruise_speed_mps=12.0), 0.0
    for _ in range(steps):
        plan = controller.solve(plant.state.copy(), envelope, benchmark_curvature, 12.0)
        qp = controller.qp
        exact = exact_qp_solution(QpData(P=qp.P, q=qp.q, A=qp.A, lower=qp.l, upper=qp.u,
                                         P_changed=False), "piqp")
        assert exact.x is not None
        largest = max(largest, float(np.abs(qp.layout.states(exact.x)[:, 1]
                                            - plan.states[:, 1]).max()))
        plant.step(plan.first_input)
    assert row.max_exact_distance_cm == pytest.approx(100.0 * largest, abs=1e-9)
    assert row.max_exact_distance_cm > 0.0  # a check that compared nothing would give 0
