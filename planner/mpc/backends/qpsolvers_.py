"""``qpsolvers:<solver>``: any solver that qpsolvers reaches (for cross-checks; no warm start).

Also :func:`exact_qp_solution`, the tight reference solve the tests and benchmarks compare with.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from planner.mpc.backends.base import (
    BackendOptions,
    QpBackend,
    QpSolution,
    register_backend,
    require_bool,
    require_int,
)
from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["QpsolversBackend", "QpsolversOptions", "exact_qp_solution"]


@dataclass(frozen=True)
class QpsolversOptions(BackendOptions):
    """OSQP's tolerances when qpsolvers calls OSQP (the other solvers run at tight tolerances)."""

    eps_abs: float = 1e-3
    """OSQP's absolute tolerance (``MpcSettings.eps_abs``)."""
    eps_rel: float = 1e-3
    """OSQP's relative tolerance (``MpcSettings.eps_rel``)."""
    polishing: bool = True
    """OSQP's polishing (``MpcSettings.polishing``)."""
    max_iter: int = 4000
    """OSQP's iteration limit (``MpcSettings.max_iter``)."""

    def __post_init__(self) -> None:
        require_range("eps_abs", self.eps_abs, 0.0, 1.0)
        require_range("eps_rel", self.eps_rel, 0.0, 1.0, low_inclusive=True)
        require_int("max_iter", self.max_iter, 1, 10_000_000)
        require_bool("polishing", self.polishing)

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> QpsolversOptions:
        """The options of ``settings``.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        QpsolversOptions
            The options.
        """
        return cls(eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, polishing=settings.polishing,
                   max_iter=settings.max_iter)

    def tolerances(self, solver: str) -> dict[str, object]:
        """The keywords qpsolvers passes to ``solver``.

        Interior-point solvers gain little from loose tolerances, and this backend is for
        cross-checks: they run tight; OSQP through qpsolvers uses the MPC's tolerances.

        Parameters
        ----------
        solver
            A qpsolvers solver name.

        Returns
        -------
        dict
            Keyword arguments for ``qpsolvers.solve_problem``.
        """
        if solver != "osqp":
            return dict(_TIGHT_TOLERANCES.get(solver, {}))
        return {"eps_abs": self.eps_abs, "eps_rel": self.eps_rel, "polishing": self.polishing,
                "max_iter": self.max_iter}


def _qpsolvers_problem(qp: QpData) -> qpsolvers.Problem:
    """The QP in qpsolvers' form: equalities where l == u, one-sided inequalities elsewhere."""
    upper = qp.P
    full = (upper + upper.T - sp.diags(upper.diagonal())).tocsc()
    a = qp.A.tocsr()
    equal = qp.lower == qp.upper
    has_upper = ~equal & np.isfinite(qp.upper)
    has_lower = ~equal & np.isfinite(qp.lower)
    g = sp.vstack([a[has_upper], -a[has_lower]], format="csc")
    h = np.concatenate([qp.upper[has_upper], -qp.lower[has_lower]])
    return qpsolvers.Problem(full, qp.q.copy(), g, h, a[equal].tocsc(), qp.lower[equal].copy())


def _solution_iterations(solution: qpsolvers.Solution) -> int:
    info = solution.extras.get("info") if isinstance(solution.extras, dict) else None
    for attribute in ("iter", "iterations"):
        if info is not None and hasattr(info, attribute):
            return int(getattr(info, attribute))
    if isinstance(solution.extras, dict) and "iterations" in solution.extras:
        return int(solution.extras["iterations"])
    return -1


_TIGHT_TOLERANCES: dict[str, dict[str, object]] = {
    "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-10,
             "eps_duality_gap_rel": 1e-10},
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12,
                 "tol_ktratio": 1e-10, "max_iter": 500},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200_000},
}


@register_backend("qpsolvers")
class QpsolversBackend(QpBackend):
    """A solver reached through qpsolvers, for cross-checks (assembles the problem every call).

    Named ``qpsolvers:<solver>``. OSQP through qpsolvers runs at the MPC's tolerances, the
    interior-point solvers tight (:class:`QpsolversOptions`).

    Parameters
    ----------
    settings
        The MPC's settings.
    qp
        A QP of the pattern.
    option
        The qpsolvers solver's name (default ``piqp``).
    """

    supports_warm_start = False
    takes_option = True
    options_type = QpsolversOptions

    @classmethod
    def options(cls) -> tuple[str, ...]:
        """The solvers qpsolvers finds installed.

        Returns
        -------
        tuple of str
            Their names.
        """
        return tuple(qpsolvers.available_solvers)

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = "piqp") -> None:
        super().__init__(settings, qp, option)
        solver = option or "piqp"
        if solver not in qpsolvers.available_solvers:
            raise InvalidInputError(
                f"qpsolvers solver {solver!r} is not installed; available: "
                f"{sorted(qpsolvers.available_solvers)} (pip install \"preemptive-planner[crosscheck]\")"
            )
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.solver_options: QpsolversOptions = QpsolversOptions.from_settings(settings)
        self.tolerances = self.solver_options.tolerances(solver)

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` (no warm start; see :meth:`QpBackend.solve`).

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            Ignored.

        Returns
        -------
        QpSolution
            The solution (no multipliers).
        """
        return _solve_with_qpsolvers(qp, self.solver, self.tolerances)


def _solve_with_qpsolvers(qp: QpData, solver: str, tolerances: Mapping[str, Any]) -> QpSolution:
    problem = _qpsolvers_problem(qp)
    start = time.perf_counter()
    try:
        solution = qpsolvers.solve_problem(problem, solver=solver, **tolerances)
    except Exception as error:  # a third-party solver may raise anything; report it as a status
        return QpSolution(None, None, SolverStatus.SOLVER_ERROR, -1, time.perf_counter() - start,
                          detail=type(error).__name__)
    elapsed = time.perf_counter() - start
    found = bool(solution.found) and solution.x is not None and bool(np.isfinite(solution.x).all())
    return QpSolution(
        x=np.asarray(solution.x, float) if found else None,
        y=None,
        status=SolverStatus.SOLVED if found else SolverStatus.FAILED,
        iterations=_solution_iterations(solution),
        solve_time_s=elapsed,
    )


def exact_qp_solution(qp: QpData, solver: str = "piqp") -> QpSolution:
    """Solve a QP to tight tolerances (1e-10 to 1e-12 for interior-point solvers), for reference.

    Parameters
    ----------
    qp
        The QP.
    solver
        A qpsolvers solver name.

    Returns
    -------
    QpSolution
        The solution (no multipliers).
    """
    if solver not in qpsolvers.available_solvers:
        raise InvalidInputError(
            f"reference solver {solver!r} is not installed; available: "
            f"{sorted(qpsolvers.available_solvers)}"
        )
    return _solve_with_qpsolvers(qp, solver, _TIGHT_TOLERANCES.get(solver, {}))
