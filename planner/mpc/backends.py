"""QP backends: each is built once for a sparsity pattern and then updated in place every cycle.

* ``osqp``: osqp-python with a persistent workspace (vectors and matrix values updated, primal and
  dual warm start);
* ``casadi-osqp``: CasADi's conic interface with its OSQP plugin, wrapped in one CasADi function
  that is called through a zero-copy buffer (warm start via ``warm_start_primal``/``_dual``);
* ``piqp``: the PIQP interior-point solver with a persistent workspace (matrices and vectors
  updated in place; the single-variable rows become variable bounds). Interior-point, so no
  warm start, but its iteration count hardly depends on the active set (8-25 on the captured
  hard QPs, where ADMM needs hundreds);
* ``osqp-piqp``: OSQP capped at ``max_iter`` iterations, PIQP for the QPs it does not finish
  (the planner's default: a bounded cycle, exact plans where the active set changes);
* ``osqp-setup-every-cycle``: OSQP set up from scratch every cycle (how several stacks call it);
* ``qpsolvers:<solver>``: any solver that qpsolvers reaches (for cross-checks; no warm start).

A backend is one :class:`QpBackend` subclass decorated with :func:`register_backend`; nothing
else lists the names (:func:`available_backends`, :func:`make_backend` and the settings'
validation read the registry).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import casadi as ca
import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData, QpLayout
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError, Registry, SolverError

__all__ = [
    "BACKENDS",
    "CasadiOsqpBackend",
    "OsqpBackend",
    "OsqpPiqpBackend",
    "OsqpSetupEveryCycleBackend",
    "PiqpBackend",
    "QpBackend",
    "QpSolution",
    "QpsolversBackend",
    "available_backends",
    "check_backend_name",
    "exact_qp_solution",
    "make_backend",
    "register_backend",
]

_OSQP_STATUS = {
    1: SolverStatus.SOLVED,
    2: SolverStatus.SOLVED_INACCURATE,
    3: SolverStatus.INFEASIBLE,
    4: SolverStatus.INFEASIBLE,
    5: SolverStatus.DUAL_INFEASIBLE,
    6: SolverStatus.DUAL_INFEASIBLE,
    7: SolverStatus.MAX_ITERATIONS,
    8: SolverStatus.TIME_LIMIT,
    9: SolverStatus.NON_CONVEX,
    10: SolverStatus.INTERRUPTED,
    11: SolverStatus.UNSOLVED,
}


@dataclass(frozen=True)
class QpSolution:
    """What a backend returns for one QP."""

    x: np.ndarray | None
    """Primal solution, shape (n,), or None when the solver produced none."""
    y: np.ndarray | None
    """Constraint multipliers, shape (m,), or None when not available."""
    status: SolverStatus
    """How the solve ended."""
    iterations: int
    """Solver iterations (-1 when the backend does not report them)."""
    solve_time_s: float
    """Wall time of the call that solves the QP (after its values are handed over) [s]."""
    detail: str = ""
    """More about the solve: the exception type of a :attr:`SolverStatus.SOLVER_ERROR`, or
    ``piqp`` when a hybrid backend handed the QP over."""
    update_time_s: float = 0.0
    """Time spent handing the new values to the solver's workspace [s] (OSQP refactorises its
    KKT matrix there when the constraint matrix changed)."""


def _osqp_solution(status_val: int, x: np.ndarray, y: np.ndarray, iterations: int,
                   solve_time_s: float, update_time_s: float = 0.0) -> QpSolution:
    """A :class:`QpSolution` from OSQP's status code and iterate (primal and dual only when solved)."""
    status = _OSQP_STATUS.get(int(status_val), SolverStatus.UNSOLVED)
    solved = status.usable
    return QpSolution(
        x=np.array(x) if solved else None,
        y=np.array(y) if solved else None,
        status=status,
        iterations=iterations,
        solve_time_s=solve_time_s,
        update_time_s=update_time_s,
    )


class QpBackend(ABC):
    """A QP solver bound to one sparsity pattern; :meth:`solve` updates values in place.

    Subclasses are registered with :func:`register_backend`. A backend whose name takes an
    option (``qpsolvers:<solver>``) sets :attr:`takes_option` and lists the options that work
    here in :meth:`options`.
    """

    name: str = ""
    """Registered name (set by :func:`register_backend`)."""
    supports_warm_start: bool = False
    """True when :meth:`solve` uses the primal/dual warm start it is given."""
    takes_option: bool = False
    """True when the backend is named ``<name>:<option>``."""

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        self.settings = settings
        self.n_variables = qp.P.shape[0]
        self.n_constraints = qp.A.shape[0]
        self.option = option

    @classmethod
    def available(cls) -> bool:
        """True when the backend can be built in this installation."""
        return True

    @classmethod
    def options(cls) -> tuple[str, ...]:
        """The options that work here (for :attr:`takes_option` backends)."""
        return ()

    @abstractmethod
    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve a QP of the pattern given at construction, warm-started from ``x0``/``y0``."""

    def restart(self) -> bool:
        """Forget the last iterate and whatever the solver adapted since its set-up.

        The next solve then behaves as the first one of a new backend, without the cost of a new
        set-up. Returns False when this backend cannot do that (the caller builds a new one).
        """
        return False

    # The hooks of a hybrid backend (a fast iterative solver with an exact one behind it). The
    # controller calls them on every backend; these defaults are a backend with nothing behind
    # it, so that the controller needs no test of the backend's type.
    hands_over: bool = False
    """True when the backend has an exact solver behind its own (:meth:`hand_over`): the
    controller then hands it the QPs whose active set moved and checks its solutions'
    consistency, continuing (:meth:`continue_solve`) or handing over those that fail."""

    @property
    def after_handover(self) -> bool:
        """True right after a hand-over (a hybrid backend's iterative solver on its short limit)."""
        return False

    def hand_over(self, qp: QpData, first: QpSolution | None = None) -> QpSolution:
        """Solve ``qp`` exactly, after the backend's own attempt ``first`` or without one.

        A backend with nothing behind it solves it the one way it has.
        """
        return self.solve(qp)

    def continue_solve(self, first: QpSolution, max_iter: int) -> QpSolution:
        """``first`` continued at tighter tolerances for up to ``max_iter`` iterations.

        A backend that cannot continue a solve returns ``first``.
        """
        return first


_B = TypeVar("_B", bound=type[QpBackend])

BACKENDS: Registry[type[QpBackend]] = Registry("QP backend")
"""Registered backend classes by name (add one with :func:`register_backend`)."""


def register_backend(name: str) -> Callable[[_B], _B]:
    """Register a :class:`QpBackend` subclass under ``name`` (a class decorator).

    Examples
    --------
    >>> @register_backend("my-solver")  # doctest: +SKIP
    ... class MySolverBackend(QpBackend):
    ...     def solve(self, qp, x0=None, y0=None): ...
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise InvalidInputError(f"a backend name must be a non-empty string without ':', got {name!r}")

    def decorate(cls: _B) -> _B:
        if not (isinstance(cls, type) and issubclass(cls, QpBackend)):
            raise InvalidInputError(f"{cls!r} is not a QpBackend subclass")
        BACKENDS.add(name, cls)  # raises for a name already registered
        cls.name = name
        return cls

    return decorate


def _osqp_options(settings: MpcSettings) -> dict[str, Any]:
    """OSQP's settings from the MPC's (shared by the osqp backends)."""
    options: dict[str, Any] = {
        "verbose": False, "eps_abs": settings.eps_abs, "eps_rel": settings.eps_rel,
        "polishing": settings.polishing, "max_iter": settings.max_iter,
        "check_termination": settings.check_termination, "scaling": settings.osqp_scaling,
        "rho": settings.osqp_rho, "adaptive_rho": settings.osqp_adaptive_rho,
        "check_dualgap": settings.osqp_check_dualgap}
    if settings.time_limit_s > 0.0:
        options["time_limit"] = settings.time_limit_s
    return options


def _corner_row_weights(settings: MpcSettings, qp: QpData) -> np.ndarray | None:
    """Weights of ``qp``'s rows for OSQP, or None for the QP as it is.

    ``settings.osqp_corner_row_weight`` on the body-corner rows, 1 elsewhere; None when that
    weight is 1 or ``qp`` is not the MPC's QP of ``settings.horizon_steps``.
    """
    weight = settings.osqp_corner_row_weight
    layout = QpLayout(settings.horizon_steps)
    if weight == 1.0 or qp.A.shape != (layout.n_constraints, layout.n_variables):
        return None
    weights = np.ones(layout.n_constraints)
    weights[layout.row_fp:layout.row_speed] = weight
    return weights


@register_backend("osqp")
class OsqpBackend(QpBackend):
    """osqp-python with a persistent workspace."""

    supports_warm_start = True

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self._solver = osqp.OSQP()
        options = {**_osqp_options(settings), "warm_starting": settings.warm_start}
        # OSQP gets the rows weighted (MpcSettings.osqp_corner_row_weight): per row and per
        # entry of A, and a buffer for the weighted entries.
        rows = _corner_row_weights(settings, qp)
        self._weights = None if rows is None else (rows, rows[qp.A.indices], np.empty(qp.A.nnz))
        a_matrix, lower, upper = qp.A, qp.lower, qp.upper
        if self._weights is not None:
            a_matrix = sp.csc_matrix((qp.A.data * self._weights[1], qp.A.indices, qp.A.indptr),
                                     shape=qp.A.shape)
            lower, upper = lower * rows, upper * rows
        try:
            self._solver.setup(qp.P, qp.q, a_matrix, lower, upper, **options)
        except (ValueError, osqp.OSQPException) as error:
            raise SolverError(f"OSQP setup failed: {error!r}") from error
        # The workspace holds this QP: its first solve needs no update.
        self._setup_qp: QpData | None = qp
        # osqp-python's OSQP object wraps a compiled solver (``_solver``); its solve() and
        # update() add about 9 and 5 us per cycle in Python (a namespace of every info field,
        # bound clipping, a derivative cache) to a cycle whose QP solve takes a few hundred.
        # The compiled solver is called directly, with the bounds clipped to OSQP's infinity
        # into buffers of our own as the wrapper would; without it the wrapper is used.
        self._ext = getattr(self._solver, "_solver", None)
        if not all(hasattr(self._ext, name) for name in ("solve", "update_data_vec", "update_data_mat",
                                                         "info", "solution")):
            self._ext = None
        self._infinity = float(self._solver.constant("OSQP_INFTY"))
        self._max_iter = settings.max_iter
        self._lower = np.empty(qp.lower.size)
        self._upper = np.empty(qp.upper.size)
        self._missed_p = False  # a QP with a new Hessian went past this workspace (see skip)

    def skip(self, qp: QpData) -> None:
        """Note that ``qp`` is solved elsewhere: its Hessian, if new, goes in with the next update.

        ``P_changed`` is relative to the builder's previous QP, so after a skipped QP that changed
        it the next one may say False for a Hessian this workspace has never seen.
        """
        self._missed_p = self._missed_p or qp.P_changed

    def restart(self) -> bool:
        """Start the next solve from zero at the set-up step size (see :meth:`QpBackend.restart`).

        OSQP otherwise continues from its last iterate and its adapted ``rho``, which after a bad
        state stalls it for thousands of iterations.
        """
        self._solver.warm_start(x=np.zeros(self.n_variables), y=np.zeros(self.n_constraints))
        if self.settings.osqp_adaptive_rho:
            self._solver.update_settings(rho=self.settings.osqp_rho)
        return True

    def _update(self, qp: QpData) -> None:
        new_p = qp.P_changed or self._missed_p
        self._missed_p = False
        a_data, lower, upper = qp.A.data, qp.lower, qp.upper
        if self._weights is not None:
            rows, entries, buffer = self._weights
            a_data = np.multiply(a_data, entries, out=buffer)
            lower = np.multiply(lower, rows, out=self._lower)
            upper = np.multiply(upper, rows, out=self._upper)
        if self._ext is None:
            if new_p:
                self._solver.update(q=qp.q, l=lower, u=upper, Px=qp.P.data, Ax=a_data)
            else:
                self._solver.update(q=qp.q, l=lower, u=upper, Ax=a_data)
            return
        np.maximum(lower, -self._infinity, out=self._lower)
        np.minimum(upper, self._infinity, out=self._upper)
        self._ext.update_data_vec(q=qp.q, l=self._lower, u=self._upper)
        self._ext.update_data_mat(P_x=qp.P.data if new_p else None, P_i=None,
                                  A_x=a_data, A_i=None)

    def _run(self) -> tuple[int, int, int, float, np.ndarray, np.ndarray]:
        """Solve once: (status, polish status, iterations, solve + polish time [s], x, y)."""
        # The wall time of the call, as for the other backends: OSQP's own solve and polish
        # timers leave out part of its work in the call (about 18 us of 280 at N = 50).
        start = time.perf_counter()
        if self._ext is None:
            result = self._solver.solve(raise_error=False)
            elapsed = time.perf_counter() - start
            info, x, y = result.info, result.x, result.y
        else:
            self._ext.solve()
            elapsed = time.perf_counter() - start
            info, solution = self._ext.info, self._ext.solution
            x, y = solution.x, solution.y
        if self._weights is not None:
            y = y * self._weights[0]  # the multipliers of the QP's own (unweighted) rows
        return int(info.status_val), int(info.status_polish), int(info.iter), elapsed, x, y

    def set_max_iter(self, max_iter: int) -> None:
        """Change OSQP's iteration limit for the following solves."""
        self._max_iter = max_iter
        self._solver.update_settings(max_iter=max_iter)

    def refine(self, tolerance_factor: float, max_iter: int) -> QpSolution:
        """Continue the last solve at ``tolerance_factor`` times its tolerances.

        From where it stopped (the workspace keeps the QP), for at most ``max_iter`` more
        iterations.
        """
        st = self.settings
        self._solver.update_settings(eps_abs=tolerance_factor * st.eps_abs,
                                     eps_rel=tolerance_factor * st.eps_rel, max_iter=max_iter)
        try:
            status, _polish, iterations, solve_time, x, y = self._run()
        finally:
            self._solver.update_settings(eps_abs=st.eps_abs, eps_rel=st.eps_rel, max_iter=self._max_iter)
        return _osqp_solution(status, x, y, iterations, solve_time)

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`)."""
        start = time.perf_counter()
        if qp is self._setup_qp:
            self._setup_qp = None
        else:
            self._update(qp)
        if self.settings.warm_start and x0 is not None and y0 is not None:
            self._solver.warm_start(x=x0, y=y0 if self._weights is None else y0 / self._weights[0])
        update_time = time.perf_counter() - start
        status, polish, iterations, solve_time, x, y = self._run()
        if self.settings.polishing and status == 1 and polish != 1:
            # Polishing guessed the active set wrong: continue (warm) at 100x tighter tolerances,
            # which rarely costs more than a few dozen iterations and restores the exact answer.
            st = self.settings
            self._solver.update_settings(eps_abs=0.01 * st.eps_abs, eps_rel=0.01 * st.eps_rel)
            status, polish, more, more_time, x, y = self._run()
            self._solver.update_settings(eps_abs=st.eps_abs, eps_rel=st.eps_rel)
            iterations += more
            solve_time += more_time
        return _osqp_solution(status, x, y, iterations, solve_time, update_time)


@register_backend("osqp-setup-every-cycle")
class OsqpSetupEveryCycleBackend(QpBackend):
    """OSQP set up from freshly assembled matrices every cycle, without warm start.

    This is how several production stacks call OSQP; it is kept for comparison.
    """

    supports_warm_start = False

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`)."""
        st = self.settings
        # Assemble both matrices from (row, column, value) triplets, as such stacks do per cycle.
        p_coo, a_coo = qp.P.tocoo(), qp.A.tocoo()
        p_matrix = sp.coo_matrix((p_coo.data, (p_coo.row, p_coo.col)), shape=qp.P.shape).tocsc()
        a_matrix = sp.coo_matrix((a_coo.data, (a_coo.row, a_coo.col)), shape=qp.A.shape).tocsc()
        solver = osqp.OSQP()
        options = {**_osqp_options(st), "warm_starting": False}
        start = time.perf_counter()  # the set-up is part of this backend's solve
        solver.setup(p_matrix, qp.q.copy(), a_matrix, qp.lower.copy(), qp.upper.copy(), **options)
        result = solver.solve(raise_error=False)
        elapsed = time.perf_counter() - start
        return _osqp_solution(result.info.status_val, result.x, result.y, int(result.info.iter),
                              elapsed)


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


@register_backend("casadi-osqp")
class CasadiOsqpBackend(QpBackend):
    """CasADi's conic interface with the OSQP plugin, called through a zero-copy buffer."""

    supports_warm_start = True

    @classmethod
    def available(cls) -> bool:
        """True when this CasADi build has its OSQP plugin."""
        return bool(ca.has_conic("osqp"))

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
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
        options: dict[str, Any] = {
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
            # CasADi's type stubs ask for a size; the binding takes it from the buffer.
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._buffer.set_res(0, memoryview(self._x))  # type: ignore[call-arg, arg-type]
        self._buffer.set_res(1, memoryview(self._lam_a))  # type: ignore[call-arg, arg-type]

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`)."""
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
        status = _CASADI_OSQP_STATUS.get(raw, SolverStatus.FAILED)
        solved = status.usable and bool(np.isfinite(self._x).all())
        return QpSolution(
            x=self._x.copy() if solved else None,
            y=self._lam_a.copy() if solved else None,
            status=status if solved or not status.usable else SolverStatus.FAILED,
            detail="" if status is not SolverStatus.FAILED else raw,
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=elapsed,
        )


_CASADI_OSQP_STATUS = {
    "solved": SolverStatus.SOLVED, "solved inaccurate": SolverStatus.SOLVED_INACCURATE,
    "primal infeasible": SolverStatus.INFEASIBLE, "dual infeasible": SolverStatus.DUAL_INFEASIBLE,
    "maximum iterations reached": SolverStatus.MAX_ITERATIONS,
    "run time limit reached": SolverStatus.TIME_LIMIT,
}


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


@register_backend("qpsolvers")
class QpsolversBackend(QpBackend):
    """A solver reached through qpsolvers, for cross-checks (assembles the problem every call).

    Named ``qpsolvers:<solver>``.
    """

    supports_warm_start = False
    takes_option = True

    @classmethod
    def options(cls) -> tuple[str, ...]:
        """The solvers qpsolvers finds installed."""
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
        # Interior-point solvers gain little from loose tolerances, and this backend is for
        # cross-checks: they run tight; OSQP through qpsolvers uses the MPC's tolerances.
        self.tolerances = _TIGHT_TOLERANCES.get(solver, {}) if solver != "osqp" else {
            "eps_abs": settings.eps_abs, "eps_rel": settings.eps_rel,
            "polishing": settings.polishing, "max_iter": settings.max_iter}

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`)."""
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
    """Solve a QP to tight tolerances (1e-10 to 1e-12 for interior-point solvers), for reference."""
    if solver not in qpsolvers.available_solvers:
        raise InvalidInputError(
            f"reference solver {solver!r} is not installed; available: "
            f"{sorted(qpsolvers.available_solvers)}"
        )
    return _solve_with_qpsolvers(qp, solver, _TIGHT_TOLERANCES.get(solver, {}))


def _row_submatrix(matrix: sp.csc_matrix, rows: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """The rows ``rows`` of a CSC matrix as CSC, and where its values come from in ``.data``."""
    labelled = sp.csc_matrix((np.arange(1, matrix.nnz + 1, dtype=float), matrix.indices,
                              matrix.indptr), shape=matrix.shape)
    sub = labelled.tocsr()[rows].tocsc()
    sub.sort_indices()
    source = sub.data.astype(np.intp) - 1
    sub.data = matrix.data[source]
    return sub, source


@register_backend("piqp")
class PiqpBackend(QpBackend):
    """PIQP (proximal interior point) with a persistent workspace, updated in place.

    The constraint rows are split once, from the pattern: rows with ``l == u`` are equalities,
    rows with a single unit entry are variable bounds (the MPC's input, state and slack limits),
    the rest two-sided inequalities. An interior-point method does not use a warm start; its
    iteration count barely depends on the active set, which is what bounds the cycle when the
    active set changes (ADMM then needs hundreds of iterations).
    """

    supports_warm_start = False

    @classmethod
    def available(cls) -> bool:
        """True when the piqp package is installed."""
        import importlib.util

        return importlib.util.find_spec("piqp") is not None

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        try:
            import piqp
        except ImportError as error:  # pragma: no cover - depends on the installation
            raise SolverError('the piqp backend needs PIQP: pip install "preemptive-planner[crosscheck]"'
                              ) from error
        self._piqp = piqp
        a = qp.A.tocsr()
        counts = np.diff(a.indptr)
        first = a.indptr[:-1]
        unit = np.zeros(a.shape[0], dtype=bool)
        has = counts == 1
        unit[has] = a.data[first[has]] == 1.0
        equal = (qp.lower == qp.upper) & ~unit
        general = ~equal & ~unit
        self._equal, self._general = np.flatnonzero(equal), np.flatnonzero(general)
        self._bound_rows = np.flatnonzero(unit)
        self._bound_cols = a.indices[first[unit]]
        # One bound row per variable (the MPC's layout) is a plain scatter; several need the
        # tightest of them (ufunc.at, several times slower).
        self._one_row_per_bound = bool(np.unique(self._bound_cols).size == self._bound_cols.size)
        self._a_eq, self._eq_source = _row_submatrix(qp.A, self._equal)
        self._g, self._g_source = _row_submatrix(qp.A, self._general)
        self._p = qp.P.copy()
        self._solver = piqp.SparseSolver()
        st = self._solver.settings
        st.verbose = False
        st.max_iter = min(settings.max_iter, 500)
        st.eps_abs = st.eps_duality_gap_abs = settings.piqp_eps_abs
        st.eps_rel = st.eps_duality_gap_rel = settings.piqp_eps_rel
        st.compute_timings = True
        # The equilibration from the set-up is kept on updates: the QPs share their sparsity and
        # scales (the controller sets up on a nominal one). Measured on the learned closed loop
        # (8 scenarios x 3 seeds): the same iterations and hand-overs (197 vs 198), about 0.1 ms
        # less per hand-over and a p99 cycle 0.1-0.2 ms lower.
        st.preconditioner_reuse_on_update = True
        self._solver.setup(self._p, qp.q.copy(), self._a_eq, qp.lower[self._equal].copy(),
                           self._g, *self._general_bounds(qp), *self._variable_bounds(qp))
        # The workspace holds this QP: its first solve needs no update.
        self._setup_qp: QpData | None = qp

    def _general_bounds(self, qp: QpData) -> tuple[np.ndarray, np.ndarray]:
        return qp.lower[self._general].copy(), qp.upper[self._general].copy()

    def _variable_bounds(self, qp: QpData) -> tuple[np.ndarray, np.ndarray]:
        lower = np.full(self.n_variables, -np.inf)
        upper = np.full(self.n_variables, np.inf)
        if self._one_row_per_bound:
            lower[self._bound_cols] = qp.lower[self._bound_rows]
            upper[self._bound_cols] = qp.upper[self._bound_rows]
        else:
            np.maximum.at(lower, self._bound_cols, qp.lower[self._bound_rows])
            np.minimum.at(upper, self._bound_cols, qp.upper[self._bound_rows])
        return lower, upper

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`)."""
        begin = time.perf_counter()
        if qp is self._setup_qp:
            self._setup_qp = None
        else:
            self._a_eq.data[:] = qp.A.data[self._eq_source]
            self._g.data[:] = qp.A.data[self._g_source]
            h_l, h_u = self._general_bounds(qp)
            x_l, x_u = self._variable_bounds(qp)
            p_matrix = None
            # Compared, not taken from ``qp.P_changed``: that flag is relative to the builder's
            # previous QP, and a hybrid backend hands PIQP only some of them.
            if not np.array_equal(self._p.data, qp.P.data):
                self._p.data[:] = qp.P.data
                p_matrix = self._p
            self._solver.update(P=p_matrix, c=qp.q, A=self._a_eq, b=qp.lower[self._equal],
                                G=self._g, h_l=h_l, h_u=h_u, x_l=x_l, x_u=x_u)
        start = time.perf_counter()
        status = self._solver.solve()
        elapsed = time.perf_counter() - start
        result = self._solver.result
        solved = status == self._piqp.PIQP_SOLVED
        x = np.array(result.x) if solved else None
        if x is not None and not np.isfinite(x).all():
            x, solved = None, False
        y = None
        if solved:
            # Multipliers in OSQP's convention (one per row of l <= Az <= u, positive where the
            # upper bound is active), checked against stationarity P z + q + A'y = 0.
            y = np.zeros(self.n_constraints)
            y[self._equal] = result.y
            y[self._general] = np.asarray(result.z_u) - np.asarray(result.z_l)
            y[self._bound_rows] = (np.asarray(result.z_bu) - np.asarray(result.z_bl))[self._bound_cols]
        return QpSolution(
            x=x, y=y,
            status=SolverStatus.SOLVED if solved else (
                SolverStatus.MAX_ITERATIONS if status == self._piqp.PIQP_MAX_ITER_REACHED
                else SolverStatus.FAILED),
            iterations=int(result.info.iter),
            solve_time_s=elapsed,
            detail="" if solved else str(status),
            update_time_s=start - begin,
        )


@register_backend("osqp-piqp")
class OsqpPiqpBackend(QpBackend):
    """OSQP (warm-started ADMM) with an iteration cap, and PIQP for the QPs it does not finish.

    ADMM is fastest while the active set stays put, which is most cycles, and slow exactly when
    it changes (a pedestrian steps out, slack becomes active: hundreds to thousands of
    iterations, and centimetres from the exact answer when stopped early). An interior-point
    method needs 10-50 iterations whatever the active set. So OSQP runs up to
    ``settings.max_iter`` iterations; a QP it has not solved by then (or solved only
    inaccurately) is handed to PIQP from scratch, whose multipliers then warm-start OSQP's next
    cycle. :attr:`handovers` counts the hand-overs; the solution's ``detail`` says ``piqp``.
    """

    supports_warm_start = True
    hands_over = True

    @classmethod
    def available(cls) -> bool:
        """True when PIQP is installed."""
        return PiqpBackend.available()

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self._osqp = OsqpBackend(settings, qp)
        # Both workspaces are built here (PIQP's costs about as much as OSQP's, 1 ms at N = 50),
        # which the controller does before the closed loop starts, so that the first hand-over
        # of a run costs no more than the others.
        self._piqp = PiqpBackend(settings, qp)
        self.handovers = 0
        """QPs handed to PIQP so far."""
        self.solves = 0
        """QPs solved so far."""
        self._short = False  # OSQP on its short limit (after a hand-over)

    @property
    def after_handover(self) -> bool:
        """True right after a hand-over (OSQP on ``settings.max_iter_after_handover``).

        Until OSQP solves a QP within that limit again.
        """
        return self._short

    def restart(self) -> bool:
        """Restart OSQP (see :meth:`OsqpBackend.restart`); PIQP keeps nothing between solves."""
        self._limit(short=False)
        return self._osqp.restart()

    def _limit(self, short: bool) -> None:
        if short != self._short:
            st = self.settings
            self._osqp.set_max_iter(st.max_iter_after_handover if short else st.max_iter)
            self._short = short

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`).

        After a hand-over OSQP gets ``settings.max_iter_after_handover`` iterations, until it
        solves a QP within them again.
        """
        self.solves += 1
        first = self._osqp.solve(qp, x0, y0)
        if first.status is SolverStatus.SOLVED:
            self._limit(short=False)
            return first
        return self.hand_over(qp, first)

    def continue_solve(self, first: QpSolution, max_iter: int) -> QpSolution:
        """:meth:`refine` (the hook the controller calls)."""
        return self.refine(first, max_iter)

    def refine(self, first: QpSolution, max_iter: int) -> QpSolution:
        """OSQP's ``first`` solution continued at 10x tighter tolerances.

        See :meth:`OsqpBackend.refine`; iterations and times of both are summed, ``detail`` says
        ``refined``.
        """
        more = self._osqp.refine(0.1, max_iter)
        return QpSolution(more.x, more.y, more.status, first.iterations + more.iterations,
                          first.solve_time_s + more.solve_time_s,
                          detail="refined" if more.status.usable else more.detail,
                          update_time_s=first.update_time_s)

    def hand_over(self, qp: QpData, first: QpSolution | None = None) -> QpSolution:
        """Solve ``qp`` with PIQP, after OSQP's ``first`` attempt or (None) without one.

        Used when OSQP did not solve it, when the caller rejects its solution, or when the
        caller knows that OSQP would need hundreds of iterations; iterations and times of both
        attempts are summed. Either way OSQP is on its short limit from the next QP.
        """
        self.handovers += 1
        if first is None:
            self.solves += 1
            self._osqp.skip(qp)
            first = QpSolution(None, None, SolverStatus.UNSOLVED, 0, 0.0)
        self._limit(short=True)
        second = self._piqp.solve(qp)
        iterations = first.iterations + second.iterations if first.iterations >= 0 else second.iterations
        return QpSolution(second.x, second.y, second.status, iterations,
                          first.solve_time_s + second.solve_time_s,
                          detail="piqp" if second.status.usable else second.detail,
                          update_time_s=first.update_time_s + second.update_time_s)


def available_backends() -> list[str]:
    """Names of the registered backends that can be built here, sorted.

    (``name:option`` for backends that take an option).
    """
    names: list[str] = []
    for name, cls in BACKENDS.items():
        if not cls.available():
            continue
        names += [f"{name}:{option}" for option in cls.options()] if cls.takes_option else [name]
    return sorted(names)


def check_backend_name(name: str) -> tuple[type[QpBackend], str | None]:
    """The backend class and option of ``name``; raises for a name that is not registered."""
    family, _, option = str(name).partition(":")
    cls = BACKENDS.get(family)
    if cls is None or cls.takes_option != bool(option):
        raise InvalidInputError(f"unknown QP backend {name!r}; choose one of {available_backends()}")
    return cls, option or None


def make_backend(name: str, settings: MpcSettings, qp: QpData) -> QpBackend:
    """Build the backend called ``name`` for the sparsity pattern of ``qp``."""
    cls, option = check_backend_name(name)
    return cls(settings, qp, option)
