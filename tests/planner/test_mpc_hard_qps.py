"""The hardest QPs of the learned policy's closed loop (a fixture): bounded and exact.

``data/hard_qps.npz`` holds the 8 QPs (with the warm start the controller gave them) that took
OSQP the most iterations over the 8 study scenarios x 3 seeds, captured with
``preempt bench solver --capture-hard-qps tests/planner/data/hard_qps.npz``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.solver_timing import CapturedQp, read_qp_set, write_qp_set
from planner import PlannerSettings
from planner.mpc import OsqpPiqpBackend, QpLayout, exact_qp_solution, make_backend

FIXTURE = Path(__file__).parent / "data" / "hard_qps.npz"
HARD = read_qp_set(FIXTURE)
SETTINGS = PlannerSettings().mpc
LAYOUT = QpLayout(SETTINGS.horizon_steps)
# PIQP needs 10-50 iterations whatever the QP; the bound is OSQP's cap plus that.
PIQP_ITERATIONS = 60


def _lateral_distance(x: np.ndarray, exact: np.ndarray) -> float:
    return float(np.abs(LAYOUT.states(x)[:, 1] - LAYOUT.states(exact)[:, 1]).max())


def test_fixture_is_hard_for_osqp_alone() -> None:
    """Without the cap and the hand-over, OSQP needs more than the cap on these QPs."""
    alone = replace(SETTINGS, backend="osqp", max_iter=10_000)
    iterations = []
    for item in HARD:
        solution = make_backend("osqp", alone, item.qp).solve(item.qp, item.warm_x, item.warm_y)
        iterations.append(solution.iterations)
    assert max(iterations) > SETTINGS.max_iter


@pytest.mark.parametrize("index", range(len(HARD)), ids=[q.label for q in HARD])
def test_hard_qp_solves_within_the_bound_and_1_cm_of_an_exact_solve(index: int) -> None:
    item = HARD[index]
    solution = make_backend(SETTINGS.backend, SETTINGS, item.qp).solve(item.qp, item.warm_x, item.warm_y)
    assert solution.status.usable and solution.x is not None
    assert solution.iterations <= SETTINGS.max_iter + PIQP_ITERATIONS
    for solver in ("clarabel", "piqp"):
        exact = exact_qp_solution(item.qp, solver)
        assert exact.x is not None
        assert _lateral_distance(solution.x, exact.x) <= 0.01


def test_qp_set_file_round_trip(tmp_path: Path) -> None:
    path = write_qp_set(HARD[:2], tmp_path / "set.npz")
    back = read_qp_set(path)
    assert [q.label for q in back] == [q.label for q in HARD[:2]]
    for a, b in zip(back, HARD[:2], strict=True):
        np.testing.assert_array_equal(a.qp.A.toarray(), b.qp.A.toarray())
        np.testing.assert_array_equal(a.qp.q, b.qp.q)
        np.testing.assert_array_equal(a.qp.upper, b.qp.upper)
        assert (a.warm_x is None) == (b.warm_x is None)
    assert not list(tmp_path.glob("*.tmp"))


def test_qp_set_file_errors_name_the_file(tmp_path: Path) -> None:
    from preempt_base import InvalidInputError

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(InvalidInputError, match=r"bad\.npz"):
        read_qp_set(bad)
    with pytest.raises(InvalidInputError, match="no QPs"):
        write_qp_set([], tmp_path / "empty.npz")


def test_osqp_called_directly_matches_its_python_wrapper() -> None:
    """The backend's direct calls to OSQP's compiled solver give what osqp-python's wrapper gives."""
    from planner.mpc import OsqpBackend

    for item in HARD:
        direct = OsqpBackend(SETTINGS, item.qp)
        wrapped = OsqpBackend(SETTINGS, item.qp)
        assert direct._ext is not None
        wrapped._ext = None
        for backend in (direct, wrapped):
            backend.solve(item.qp)  # the set-up QP, then an update of every value
        a, b = (backend.solve(item.qp, item.warm_x, item.warm_y) for backend in (direct, wrapped))
        assert a.status == b.status and a.iterations == b.iterations
        if a.x is not None and b.x is not None:
            np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("index", range(len(HARD)))
def test_a_restarted_backend_solves_as_a_new_one(index: int) -> None:
    """After other QPs, restart() leaves OSQP as a fresh set-up would: same iterations, same answer."""
    alone = replace(SETTINGS, backend="osqp", max_iter=10_000)
    target = HARD[index]
    used = make_backend("osqp", alone, HARD[index - 1].qp)
    for item in HARD:
        used.solve(item.qp, item.warm_x, item.warm_y)
    assert used.restart()
    again = used.solve(target.qp)
    new = make_backend("osqp", alone, target.qp).solve(target.qp)
    assert again.status == new.status == "solved"
    assert again.iterations == new.iterations
    assert again.x is not None and new.x is not None
    np.testing.assert_allclose(again.x, new.x, rtol=0, atol=1e-7)  # update vs set-up scaling


def test_piqp_after_skipped_cycles_uses_the_current_hessian() -> None:
    """A hand-over sees the QP's Hessian even when it changed in cycles PIQP did not see."""
    item = HARD[0]
    hybrid = make_backend("osqp-piqp", SETTINGS, item.qp)
    hybrid.hand_over(item.qp, hybrid.solve(item.qp))  # PIQP's workspace now holds this QP
    heavier = item.qp.P.copy()
    heavier.data *= 1.5
    # P_changed=False: relative to the builder's previous QP (a cycle PIQP was not handed)
    changed = replace(item.qp, P=heavier, P_changed=False)
    got = hybrid.hand_over(changed, hybrid.solve(changed))
    exact = exact_qp_solution(changed, "clarabel")
    assert got.x is not None and exact.x is not None
    np.testing.assert_allclose(got.x, exact.x, atol=1e-5)


def test_after_a_hand_over_osqp_gets_the_short_limit_until_it_solves_again() -> None:
    item = HARD[0]
    hybrid = make_backend("osqp-piqp", SETTINGS, item.qp)
    assert isinstance(hybrid, OsqpPiqpBackend)
    handed = hybrid.solve(item.qp, item.warm_x, item.warm_y)
    assert handed.detail == "piqp" and handed.iterations >= SETTINGS.max_iter
    assert hybrid._osqp._max_iter == SETTINGS.max_iter_after_handover
    # the same QP from PIQP's exact answer: OSQP solves it within the short limit
    again = hybrid.solve(item.qp, handed.x, handed.y)
    assert again.detail == "" and again.iterations <= SETTINGS.max_iter_after_handover
    assert hybrid._osqp._max_iter == SETTINGS.max_iter
    # and a short-limited OSQP that does not finish hands over after its short limit
    hybrid.hand_over(item.qp, again)
    short = hybrid.solve(HARD[1].qp, HARD[1].warm_x, HARD[1].warm_y)
    assert short.detail == "piqp"
    assert short.iterations <= SETTINGS.max_iter_after_handover + PIQP_ITERATIONS


def test_osqp_after_a_direct_hand_over_takes_the_hessian_it_did_not_see() -> None:
    """A QP solved by PIQP alone may change the Hessian; OSQP's next update must carry it."""
    item = HARD[0]
    hybrid = make_backend("osqp-piqp", SETTINGS, item.qp)
    assert isinstance(hybrid, OsqpPiqpBackend)
    hybrid.solve(item.qp, item.warm_x, item.warm_y)
    heavier = item.qp.P.copy()
    heavier.data *= 3.0
    skipped = hybrid.hand_over(replace(item.qp, P=heavier, P_changed=True))  # no OSQP attempt
    assert skipped.detail == "piqp"
    # the next QP keeps that Hessian, so its flag (relative to the skipped QP) is False
    after = replace(item.qp, P=heavier, P_changed=False)
    hybrid._osqp.set_max_iter(20_000)
    got = hybrid._osqp.solve(after, skipped.x, skipped.y)
    exact = exact_qp_solution(after, "clarabel")
    assert got.status.usable and got.x is not None and exact.x is not None
    assert _lateral_distance(got.x, exact.x) < 0.005


def _corner_miss_and_bound(item: CapturedQp, weight: float) -> tuple[float, float]:
    """OSQP alone on a hard QP: how far its solution misses a corner row [m], and the most its
    stopping test allows there with the corner rows weighted by ``weight`` [m]."""
    settings = replace(SETTINGS, backend="osqp", max_iter=10_000, osqp_corner_row_weight=weight)
    qp = item.qp
    solution = make_backend("osqp", settings, qp).solve(qp, item.warm_x, item.warm_y)
    assert solution.status == "solved" and solution.x is not None
    rows = qp.A @ solution.x
    miss = np.maximum(qp.lower - rows, 0.0) + np.maximum(rows - qp.upper, 0.0)
    weights = np.ones(rows.size)
    weights[LAYOUT.row_fp:LAYOUT.row_speed] = weight
    # OSQP stops when ||A x - z|| <= eps_abs + eps_rel max(||A x||, ||z||) on the rows it is given
    given = np.abs(weights * np.clip(rows, qp.lower, qp.upper)).max()
    test = SETTINGS.eps_abs + SETTINGS.eps_rel * max(np.abs(weights * rows).max(), given)
    return float(miss[LAYOUT.row_fp:LAYOUT.row_speed].max()), test / weight


@pytest.mark.parametrize("weight", [2.0, 4.0])
def test_weighted_corner_rows_make_osqp_stop_closer_to_them(weight: float) -> None:
    """OSQP's stopping test holds the corner rows ``weight`` times tighter, on every hard QP;
    unweighted, it stops on some with a corner missed by more than that."""
    for item in HARD:
        miss, bound = _corner_miss_and_bound(item, weight)
        assert miss <= bound
    unweighted = [_corner_miss_and_bound(item, 1.0)[0] for item in HARD]
    assert max(unweighted) > max(_corner_miss_and_bound(item, weight)[1] for item in HARD)


@pytest.mark.parametrize("weight", [1.0, 4.0])
def test_osqp_corner_row_weight_keeps_the_solution_and_its_multipliers(weight: float) -> None:
    """OSQP is given the corner rows weighted; its caller gets the QP's own solution and
    multipliers (PIQP's as the reference, on a QP with active corner rows)."""
    item = HARD[0]
    reference = make_backend("piqp", replace(SETTINGS, backend="piqp", piqp_eps_abs=1e-8,
                                             piqp_eps_rel=1e-9), item.qp).solve(item.qp)
    assert reference.x is not None and reference.y is not None
    # active corner rows (the L1 slack weight is 100): a missing conversion would show
    assert np.abs(reference.y[LAYOUT.row_fp:LAYOUT.row_speed]).max() > 50.0
    tight = replace(SETTINGS, backend="osqp", eps_abs=1e-9, eps_rel=1e-9, polishing=True,
                    max_iter=100_000, osqp_corner_row_weight=weight)
    solution = make_backend("osqp", tight, item.qp).solve(item.qp)
    assert solution.status == "solved" and solution.x is not None and solution.y is not None
    np.testing.assert_allclose(solution.x, reference.x, atol=1e-6)
    np.testing.assert_allclose(solution.y, reference.y, atol=1e-3)
