"""``osqp``: osqp-python with a persistent workspace (values updated in place, primal and dual warm start)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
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
from planner.mpc.qp import QpData, QpLayout
from planner.mpc.settings import MpcSettings
from preempt_base import SolverError
from preempt_base.validation import require_range

__all__ = ["OsqpBackend", "OsqpOptions", "osqp_solution"]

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
class OsqpOptions(BackendOptions):
    """OSQP's settings as the MPC uses them (taken from :class:`~planner.mpc.MpcSettings`)."""

    eps_abs: float = 1e-3
    """Absolute tolerance of OSQP's stopping test (``MpcSettings.eps_abs``)."""
    eps_rel: float = 1e-3
    """Relative tolerance of OSQP's stopping test (``MpcSettings.eps_rel``)."""
    polishing: bool = True
    """Polish the solution on the guessed active set (``MpcSettings.polishing``)."""
    max_iter: int = 4000
    """Iteration limit of a solve (``MpcSettings.max_iter``)."""
    check_termination: int = 10
    """Iterations between two checks of the stopping test (``MpcSettings.check_termination``)."""
    scaling: int = 10
    """Ruiz equilibration passes (``MpcSettings.osqp_scaling``)."""
    rho: float = 0.1
    """ADMM step size at the set-up (``MpcSettings.osqp_rho``)."""
    adaptive_rho: bool = True
    """Let OSQP adapt the step size (``MpcSettings.osqp_adaptive_rho``)."""
    check_dualgap: bool = True
    """Also require a small duality gap before stopping (``MpcSettings.osqp_check_dualgap``)."""
    time_limit_s: float = 0.0
    """Wall-time limit of a solve [s]; 0 for none (``MpcSettings.time_limit_s``)."""
    warm_start: bool = True
    """Warm-start every solve from the given primal and dual (``MpcSettings.warm_start``)."""
    corner_row_weight: float = 1.0
    """Factor on the body-corner rows and their bounds as OSQP sees them
    (``MpcSettings.osqp_corner_row_weight``; 1 hands over the QP as it is)."""

    def __post_init__(self) -> None:
        require_range("eps_abs", self.eps_abs, 0.0, 1.0)
        require_range("eps_rel", self.eps_rel, 0.0, 1.0, low_inclusive=True)
        require_int("max_iter", self.max_iter, 1, 10_000_000)
        require_int("check_termination", self.check_termination, 1, 1000)
        require_int("scaling", self.scaling, 0, 100)
        require_range("rho", self.rho, 0.0, 1e6)
        require_range("time_limit_s", self.time_limit_s, 0.0, 60.0, low_inclusive=True, unit="s")
        require_range("corner_row_weight", self.corner_row_weight, 0.0, 1e3)
        for name in ("polishing", "adaptive_rho", "check_dualgap", "warm_start"):
            require_bool(name, getattr(self, name))

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> OsqpOptions:
        """OSQP's options of ``settings``.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        OsqpOptions
            The options.
        """
        return cls(eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, polishing=settings.polishing,
                   max_iter=settings.max_iter, check_termination=settings.check_termination,
                   scaling=settings.osqp_scaling, rho=settings.osqp_rho,
                   adaptive_rho=settings.osqp_adaptive_rho, check_dualgap=settings.osqp_check_dualgap,
                   time_limit_s=settings.time_limit_s, warm_start=settings.warm_start,
                   corner_row_weight=settings.osqp_corner_row_weight)

    def setup_keywords(self, warm_starting: bool | None = None) -> dict[str, object]:
        """The keywords of OSQP's ``setup``.

        Parameters
        ----------
        warm_starting
            OSQP's own warm-start switch; None takes :attr:`warm_start`.

        Returns
        -------
        dict
            Keyword arguments for ``osqp.OSQP.setup``.
        """
        keywords: dict[str, object] = {
            "verbose": False, "eps_abs": self.eps_abs, "eps_rel": self.eps_rel,
            "polishing": self.polishing, "max_iter": self.max_iter,
            "check_termination": self.check_termination, "scaling": self.scaling,
            "rho": self.rho, "adaptive_rho": self.adaptive_rho, "check_dualgap": self.check_dualgap,
            "warm_starting": self.warm_start if warm_starting is None else warm_starting}
        if self.time_limit_s > 0.0:
            keywords["time_limit"] = self.time_limit_s
        return keywords


def osqp_solution(status_val: int, x: np.ndarray, y: np.ndarray, iterations: int,
                  solve_time_s: float, update_time_s: float = 0.0) -> QpSolution:
    """A :class:`QpSolution` from OSQP's status code and iterate (primal and dual only when solved).

    Parameters
    ----------
    status_val
        OSQP's status code.
    x, y
        OSQP's primal and dual iterate.
    iterations
        Iterations of the solve.
    solve_time_s
        Wall time of the solve [s].
    update_time_s
        Wall time of the update before it [s].

    Returns
    -------
    QpSolution
        The solution.
    """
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


def _corner_row_weights(weight: float, horizon_steps: int, qp: QpData) -> np.ndarray | None:
    """Weights of ``qp``'s rows for OSQP, or None for the QP as it is.

    ``weight`` on the body-corner rows, 1 elsewhere; None when that weight is 1 or ``qp`` is
    not the MPC's QP of ``horizon_steps``.
    """
    layout = QpLayout(horizon_steps)
    if weight == 1.0 or qp.A.shape != (layout.n_constraints, layout.n_variables):
        return None
    weights = np.ones(layout.n_constraints)
    weights[layout.row_fp:layout.row_speed] = weight
    return weights


@register_backend("osqp")
class OsqpBackend(QpBackend):
    """osqp-python with a persistent workspace.

    Parameters
    ----------
    settings
        The MPC's settings (:class:`OsqpOptions` are taken from them).
    qp
        A QP of the pattern; the workspace is set up on it.
    option
        Unused (the name takes no option).
    """

    supports_warm_start = True
    options_type = OsqpOptions

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self.solver_options: OsqpOptions = OsqpOptions.from_settings(settings)
        opts = self.solver_options
        self._solver = osqp.OSQP()
        # OSQP gets the rows weighted (MpcSettings.osqp_corner_row_weight): per row and per
        # entry of A, and a buffer for the weighted entries.
        rows = _corner_row_weights(opts.corner_row_weight, settings.horizon_steps, qp)
        self._weights = None if rows is None else (rows, rows[qp.A.indices], np.empty(qp.A.nnz))
        a_matrix, lower, upper = qp.A, qp.lower, qp.upper
        if self._weights is not None:
            a_matrix = sp.csc_matrix((qp.A.data * self._weights[1], qp.A.indices, qp.A.indptr),
                                     shape=qp.A.shape)
            lower, upper = lower * rows, upper * rows
        try:
            self._solver.setup(qp.P, qp.q, a_matrix, lower, upper, **opts.setup_keywords())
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
        self._max_iter = opts.max_iter
        self._lower = np.empty(qp.lower.size)
        self._upper = np.empty(qp.upper.size)
        self._missed_p = False  # a QP with a new Hessian went past this workspace (see skip)

    def skip(self, qp: QpData) -> None:
        """Note that ``qp`` is solved elsewhere: its Hessian, if new, goes in with the next update.

        ``P_changed`` is relative to the builder's previous QP, so after a skipped QP that changed
        it the next one may say False for a Hessian this workspace has never seen.

        Parameters
        ----------
        qp
            The QP solved elsewhere.
        """
        self._missed_p = self._missed_p or qp.P_changed

    def restart(self) -> bool:
        """Start the next solve from zero at the set-up step size (see :meth:`QpBackend.restart`).

        OSQP otherwise continues from its last iterate and its adapted ``rho``, which after a bad
        state stalls it for thousands of iterations.

        Returns
        -------
        bool
            True (OSQP can).
        """
        self._solver.warm_start(x=np.zeros(self.n_variables), y=np.zeros(self.n_constraints))
        if self.solver_options.adaptive_rho:
            self._solver.update_settings(rho=self.solver_options.rho)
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
        """Change OSQP's iteration limit for the following solves.

        Parameters
        ----------
        max_iter
            The new limit.
        """
        self._max_iter = max_iter
        self._solver.update_settings(max_iter=max_iter)

    def refine(self, tolerance_factor: float, max_iter: int) -> QpSolution:
        """Continue the last solve at ``tolerance_factor`` times its tolerances.

        From where it stopped (the workspace keeps the QP), for at most ``max_iter`` more
        iterations.

        Parameters
        ----------
        tolerance_factor
            Factor on both tolerances (below 1 is tighter).
        max_iter
            Most further iterations.

        Returns
        -------
        QpSolution
            The continued solve (its own iterations and time).
        """
        opts = self.solver_options
        self._solver.update_settings(eps_abs=tolerance_factor * opts.eps_abs,
                                     eps_rel=tolerance_factor * opts.eps_rel, max_iter=max_iter)
        try:
            status, _polish, iterations, solve_time, x, y = self._run()
        finally:
            self._solver.update_settings(eps_abs=opts.eps_abs, eps_rel=opts.eps_rel,
                                         max_iter=self._max_iter)
        return osqp_solution(status, x, y, iterations, solve_time)

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`).

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            Primal and dual warm start, or None.

        Returns
        -------
        QpSolution
            The solution.
        """
        opts = self.solver_options
        start = time.perf_counter()
        if qp is self._setup_qp:
            self._setup_qp = None
        else:
            self._update(qp)
        if opts.warm_start and x0 is not None and y0 is not None:
            self._solver.warm_start(x=x0, y=y0 if self._weights is None else y0 / self._weights[0])
        update_time = time.perf_counter() - start
        status, polish, iterations, solve_time, x, y = self._run()
        if opts.polishing and status == 1 and polish != 1:
            # Polishing guessed the active set wrong: continue (warm) at 100x tighter tolerances,
            # which rarely costs more than a few dozen iterations and restores the exact answer.
            self._solver.update_settings(eps_abs=0.01 * opts.eps_abs, eps_rel=0.01 * opts.eps_rel)
            status, polish, more, more_time, x, y = self._run()
            self._solver.update_settings(eps_abs=opts.eps_abs, eps_rel=opts.eps_rel)
            iterations += more
            solve_time += more_time
        return osqp_solution(status, x, y, iterations, solve_time, update_time)
