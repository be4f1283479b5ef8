"""QP backends: each is built once for a sparsity pattern and then updated in place every cycle.

* ``osqp``: osqp-python with a persistent workspace (vectors and matrix values updated, primal and
  dual warm start);
* ``casadi-osqp``: CasADi's conic interface with its OSQP plugin, wrapped in one CasADi function
  that is called through a zero-copy buffer (warm start via ``warm_start_primal``/``_dual``);
* ``qpsolvers:<solver>``: any solver that qpsolvers reaches (for cross-checks; no warm start).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from common import InvalidInputError, SolverError
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings

__all__ = [
    "SOLVER_BACKENDS",
    "CasadiOsqpBackend",
    "OsqpBackend",
    "OsqpSetupEveryCycleBackend",
    "QpBackend",
    "QpSolution",
    "QpsolversBackend",
    "available_backends",
    "exact_qp_solution",
    "make_backend",
]

_OSQP_STATUS = {
    1: "solved",
    2: "solved-inaccurate",
    3: "infeasible",
    4: "infeasible",
    5: "dual-infeasible",
    6: "dual-infeasible",
    7: "max-iterations",
    8: "time-limit",
    9: "non-convex",
    10: "interrupted",
    11: "unsolved",
}


@dataclass(frozen=True)
class QpSolution:
    """What a backend returns for one QP."""

    x: np.ndarray | None
    """Primal solution, shape (n,), or None when the solver produced none."""
    y: np.ndarray | None
    """Constraint multipliers, shape (m,), or None when not available."""
    status: str
    """``solved``, ``solved-inaccurate``, ``infeasible``, ``max-iterations``, ``time-limit``, ..."""
    iterations: int
    """Solver iterations (-1 when the backend does not report them)."""
    solve_time_s: float
    """The solver's own solve time, as it reports it (wall clock if it does not) [s]."""


def _osqp_solution(result: Any, iterations: int, solve_time_s: float) -> QpSolution:
    """A :class:`QpSolution` from an osqp-python result (primal and dual only when solved)."""
    status = _OSQP_STATUS.get(int(result.info.status_val), "unsolved")
    solved = status in ("solved", "solved-inaccurate")
    return QpSolution(
        x=np.array(result.x) if solved else None,
        y=np.array(result.y) if solved else None,
        status=status,
        iterations=iterations,
        solve_time_s=solve_time_s,
    )


class QpBackend(ABC):
    """A QP solver bound to one sparsity pattern; :meth:`solve` updates values in place."""

    name: str = ""
    supports_warm_start: bool = False

    def __init__(self, settings: MpcSettings, qp: QpData) -> None:
        self.settings = settings
        self.n_variables = qp.P.shape[0]
        self.n_constraints = qp.A.shape[0]

    @abstractmethod
    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve a QP of the pattern given at construction, warm-started from ``x0``/``y0``."""


class OsqpBackend(QpBackend):
    """osqp-python with a persistent workspace."""

    name = "osqp"
    supports_warm_start = True

    def __init__(self, settings: MpcSettings, qp: QpData) -> None:
        super().__init__(settings, qp)
        self._solver = osqp.OSQP()
        options = {"verbose": False, "eps_abs": settings.eps_abs, "eps_rel": settings.eps_rel,
                   "polishing": settings.polishing, "max_iter": settings.max_iter,
                   "warm_starting": settings.warm_start,
                   "check_termination": settings.check_termination}
        if settings.time_limit_s > 0.0:
            options["time_limit"] = settings.time_limit_s
        try:
            self._solver.setup(qp.P, qp.q, qp.A, qp.lower, qp.upper, **options)
        except (ValueError, osqp.OSQPException) as error:
            raise SolverError(f"OSQP setup failed: {error!r}") from error
        self._fresh = True

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        if self._fresh:
            self._fresh = False
        elif qp.P_changed:
            self._solver.update(q=qp.q, l=qp.lower, u=qp.upper, Px=qp.P.data, Ax=qp.A.data)
        else:
            self._solver.update(q=qp.q, l=qp.lower, u=qp.upper, Ax=qp.A.data)
        if self.settings.warm_start and x0 is not None and y0 is not None:
            self._solver.warm_start(x=x0, y=y0)
        result = self._solver.solve(raise_error=False)
        info = result.info
        iterations, solve_time = int(info.iter), float(info.solve_time + info.polish_time)
        if self.settings.polishing and int(info.status_val) == 1 and int(info.status_polish) != 1:
            # Polishing guessed the active set wrong: continue (warm) at 100x tighter tolerances,
            # which rarely costs more than a few dozen iterations and restores the exact answer.
            st = self.settings
            self._solver.update_settings(eps_abs=0.01 * st.eps_abs, eps_rel=0.01 * st.eps_rel)
            result = self._solver.solve(raise_error=False)
            self._solver.update_settings(eps_abs=st.eps_abs, eps_rel=st.eps_rel)
            info = result.info
            iterations += int(info.iter)
            solve_time += float(info.solve_time + info.polish_time)
        return _osqp_solution(result, iterations, solve_time)


class OsqpSetupEveryCycleBackend(QpBackend):
    """OSQP set up from freshly assembled matrices every cycle, without warm start.

    This is how several production stacks call OSQP; it is kept for comparison.
    """

    name = "osqp-setup-every-cycle"
    supports_warm_start = False

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        st = self.settings
        # Assemble both matrices from (row, column, value) triplets, as such stacks do per cycle.
        p_coo, a_coo = qp.P.tocoo(), qp.A.tocoo()
        p_matrix = sp.coo_matrix((p_coo.data, (p_coo.row, p_coo.col)), shape=qp.P.shape).tocsc()
        a_matrix = sp.coo_matrix((a_coo.data, (a_coo.row, a_coo.col)), shape=qp.A.shape).tocsc()
        solver = osqp.OSQP()
        options = {"verbose": False, "eps_abs": st.eps_abs, "eps_rel": st.eps_rel,
                   "polishing": st.polishing, "max_iter": st.max_iter, "warm_starting": False}
        if st.time_limit_s > 0.0:
            options["time_limit"] = st.time_limit_s
        solver.setup(p_matrix, qp.q.copy(), a_matrix, qp.lower.copy(), qp.upper.copy(), **options)
        result = solver.solve(raise_error=False)
        info = result.info
        return _osqp_solution(result, int(info.iter),
                              float(info.setup_time + info.solve_time + info.polish_time))


def _full_symmetric_pattern(upper: sp.csc_matrix) -> tuple[sp.csc_matrix, np.ndarray]:
    """The full symmetric matrix of an upper triangle, and where its values come from."""
    coo = upper.tocoo()
    label = np.arange(coo.nnz)
    off = coo.row != coo.col
    rows = np.concatenate([coo.row, coo.col[off]])
    cols = np.concatenate([coo.col, coo.row[off]])
    labels = np.concatenate([label, label[off]]) + 1.0
    full = sp.coo_matrix((labels, (rows, cols)), shape=upper.shape).tocsc()
    full.sort_indices()
    source = full.data.astype(int) - 1
    full.data = upper.data[source]
    return full, source


def _casadi_sparsity(matrix: sp.csc_matrix) -> ca.Sparsity:
    return ca.Sparsity(matrix.shape[0], matrix.shape[1], matrix.indptr.tolist(),
                       matrix.indices.tolist())


class CasadiOsqpBackend(QpBackend):
    """CasADi's conic interface with the OSQP plugin, called through a zero-copy buffer."""

    name = "casadi-osqp"
    supports_warm_start = True

    def __init__(self, settings: MpcSettings, qp: QpData) -> None:
        super().__init__(settings, qp)
        if not ca.has_conic("osqp"):
            raise SolverError("this CasADi build has no OSQP plugin; use backend 'osqp'")
        upper = qp.P.tocsc()
        upper.sort_indices()
        self._h_full, self._h_source = _full_symmetric_pattern(upper)
        a = qp.A
        h_sp, a_sp = _casadi_sparsity(self._h_full), _casadi_sparsity(a)
        # The plugin wraps OSQP 0.6, whose option is called ``polish``. It does not tell when
        # polishing failed (the osqp backend then re-solves tighter), so with polishing it runs
        # 100x tighter from the start.
        tighter = 0.01 if settings.polishing else 1.0
        options = {
            "osqp": {"verbose": False, "eps_abs": tighter * settings.eps_abs,
                     "eps_rel": tighter * settings.eps_rel,
                     "polish": settings.polishing, "max_iter": settings.max_iter},
            "warm_start_primal": settings.warm_start,
            "warm_start_dual": settings.warm_start,
            "error_on_fail": False,
        }
        self._conic = ca.conic("mpc_qp", "osqp", {"h": h_sp, "a": a_sp}, options)
        n, m = self.n_variables, self.n_constraints
        h = ca.MX.sym("h", h_sp)
        g = ca.MX.sym("g", n)
        am = ca.MX.sym("a", a_sp)
        lba, uba = ca.MX.sym("lba", m), ca.MX.sym("uba", m)
        x0, lam_a0, lam_x0 = ca.MX.sym("x0", n), ca.MX.sym("lam_a0", m), ca.MX.sym("lam_x0", n)
        lbx = ca.DM.ones(n) * -np.inf
        ubx = ca.DM.ones(n) * np.inf
        sol = self._conic(h=h, g=g, a=am, lba=lba, uba=uba, lbx=lbx, ubx=ubx, x0=x0,
                          lam_a0=lam_a0, lam_x0=lam_x0)
        self._function = ca.Function("mpc_qp_solve", [h, g, am, lba, uba, x0, lam_a0, lam_x0],
                                     [sol["x"], sol["lam_a"]])
        self._h = self._h_full.data.copy()
        self._g = np.zeros(n)
        self._a = np.zeros(a.nnz)
        self._lba, self._uba = np.zeros(m), np.zeros(m)
        self._x0, self._lam_a0, self._lam_x0 = np.zeros(n), np.zeros(m), np.zeros(n)
        self._x, self._lam_a = np.zeros(n), np.zeros(m)
        self._buffer, self._evaluate = self._function.buffer()
        for i, array in enumerate((self._h, self._g, self._a, self._lba, self._uba, self._x0,
                                   self._lam_a0, self._lam_x0)):
            self._buffer.set_arg(i, memoryview(array))
        self._buffer.set_res(0, memoryview(self._x))
        self._buffer.set_res(1, memoryview(self._lam_a))

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        self._h[:] = qp.P.data[self._h_source]
        self._g[:] = qp.q
        self._a[:] = qp.A.data
        self._lba[:] = qp.lower
        self._uba[:] = qp.upper
        if x0 is not None and y0 is not None:
            self._x0[:] = x0
            self._lam_a0[:] = y0
        else:
            self._x0[:] = 0.0
            self._lam_a0[:] = 0.0
        start = time.perf_counter()
        self._evaluate()
        elapsed = time.perf_counter() - start
        stats = self._buffer.stats()
        raw = str(stats.get("return_status", "unknown"))
        status = {"solved": "solved", "solved inaccurate": "solved-inaccurate",
                  "primal infeasible": "infeasible", "dual infeasible": "dual-infeasible",
                  "maximum iterations reached": "max-iterations",
                  "run time limit reached": "time-limit"}.get(raw, raw.replace(" ", "-"))
        solved = status in ("solved", "solved-inaccurate") and bool(np.isfinite(self._x).all())
        return QpSolution(
            x=self._x.copy() if solved else None,
            y=self._lam_a.copy() if solved else None,
            status=status if solved or status != "solved" else "failed",
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=elapsed,
        )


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


_TIGHT_TOLERANCES = {
    "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-10,
             "eps_duality_gap_rel": 1e-10},
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12,
                 "tol_ktratio": 1e-10, "max_iter": 500},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200_000},
}


class QpsolversBackend(QpBackend):
    """A solver reached through qpsolvers, for cross-checks (assembles the problem every call)."""

    name = "qpsolvers"
    supports_warm_start = False

    def __init__(self, settings: MpcSettings, qp: QpData, solver: str = "piqp") -> None:
        super().__init__(settings, qp)
        if solver not in qpsolvers.available_solvers:
            raise InvalidInputError(
                f"qpsolvers solver {solver!r} is not installed; available: "
                f"{sorted(qpsolvers.available_solvers)} (pip install \"preemptive-planner[crosscheck]\")"
            )
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        # Interior-point solvers gain little from loose tolerances, and this backend is for
        # cross-checks: they run tight; OSQP through qpsolvers uses the MPC's tolerances.
        self.tolerances = _TIGHT_TOLERANCES.get(solver, {}) if solver != "osqp" else {
            "eps_abs": settings.eps_abs, "eps_rel": settings.eps_rel,
            "polishing": settings.polishing, "max_iter": settings.max_iter}

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        return _solve_with_qpsolvers(qp, self.solver, self.tolerances)


def _solve_with_qpsolvers(qp: QpData, solver: str, tolerances: dict[str, float]) -> QpSolution:
    problem = _qpsolvers_problem(qp)
    start = time.perf_counter()
    try:
        solution = qpsolvers.solve_problem(problem, solver=solver, **tolerances)
    except Exception as error:  # a third-party solver may raise anything; report it as a status
        return QpSolution(None, None, f"error: {type(error).__name__}", -1,
                          time.perf_counter() - start)
    elapsed = time.perf_counter() - start
    found = bool(solution.found) and solution.x is not None and bool(np.isfinite(solution.x).all())
    return QpSolution(
        x=np.asarray(solution.x, float) if found else None,
        y=None,
        status="solved" if found else "failed",
        iterations=_solution_iterations(solution),
        solve_time_s=elapsed,
    )


def exact_qp_solution(qp: QpData, solver: str = "piqp") -> QpSolution:
    """Solve a QP to tight tolerances (1e-10 to 1e-12 for interior-point solvers), for reference."""
    if solver not in qpsolvers.available_solvers:
        raise InvalidInputError(
            f"reference solver {solver!r} is not installed; available: "
            f"{sorted(qpsolvers.available_solvers)}"
        )
    return _solve_with_qpsolvers(qp, solver, _TIGHT_TOLERANCES.get(solver, {}))


SOLVER_BACKENDS: dict[str, type[QpBackend]] = {
    "casadi-osqp": CasadiOsqpBackend,
    "osqp": OsqpBackend,
    "osqp-setup-every-cycle": OsqpSetupEveryCycleBackend,
    "qpsolvers": QpsolversBackend,
}
"""Backend classes by name; ``qpsolvers`` is used as ``qpsolvers:<solver>``."""


def available_backends() -> list[str]:
    """Names of the backends that can be built here, sorted (``qpsolvers:*`` per solver)."""
    names = ["osqp", "osqp-setup-every-cycle"]
    if ca.has_conic("osqp"):
        names.append("casadi-osqp")
    names += [f"qpsolvers:{solver}" for solver in qpsolvers.available_solvers]
    return sorted(names)


def make_backend(name: str, settings: MpcSettings, qp: QpData) -> QpBackend:
    """Build the backend called ``name`` for the sparsity pattern of ``qp``."""
    family, _, solver = name.partition(":")
    if family not in SOLVER_BACKENDS or (family == "qpsolvers") != bool(solver):
        raise InvalidInputError(
            f"unknown QP backend {name!r}; choose one of {available_backends()}"
        )
    if family == "qpsolvers":
        return QpsolversBackend(settings, qp, solver)
    return SOLVER_BACKENDS[family](settings, qp)
